"""Small validators shared by the scene and profile readers.

Each takes the value, the dotted key used in messages, and raises
:class:`dvf.errors.InputError` with one line naming the key.
"""

import datetime
import math
import numbers

from .errors import InputError


def real(value, key, *, minimum=None, maximum=None, positive=False, strict_min=False):
    """A finite real number (int or float, not bool), optionally bounded."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(key, f"must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(key, f"must be finite, got {value!r}")
    if positive and value <= 0:
        raise InputError(key, f"must be > 0, got {value!r}")
    if minimum is not None and (value < minimum or (strict_min and value == minimum)):
        sign = ">" if strict_min else ">="
        raise InputError(key, f"must be {sign} {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise InputError(key, f"must be <= {maximum}, got {value!r}")
    return value


#: the largest integer any count takes: what int64 arrays and kernels hold
MAX_COUNT = 2**62


def integer(value, key, *, minimum=None, maximum=MAX_COUNT):
    """An integer (not bool, not float), bounded below by ``minimum`` (if given) and above
    by ``maximum`` (default :data:`MAX_COUNT`)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(key, f"must be an integer, got {type(value).__name__} {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise InputError(key, f"must be >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise InputError(key, f"must be <= {maximum:.3g}, got {value:.3g}")
    return value


def boolean(value, key):
    if not isinstance(value, bool):
        raise InputError(key, f"must be true or false, got {type(value).__name__} {value!r}")
    return value


def choice(value, key, options):
    if not isinstance(value, str):
        raise InputError(key, f"must be a string, one of {', '.join(options)}; got {value!r}")
    if value not in options:
        raise InputError(key, f"unknown value {value!r}{suggestion(value, options)}; valid: "
                         f"{', '.join(options)}")
    return value


def table(value, key):
    if not isinstance(value, dict):
        raise InputError(key, f"must be a table, got {type(value).__name__}")
    return value


def real_list(value, key, length=None, **bounds):
    """A list of finite reals (each checked with :func:`real`)."""
    if not isinstance(value, (list, tuple)):
        raise InputError(key, f"must be a list of numbers, got {type(value).__name__}")
    if length is not None and len(value) != length:
        raise InputError(key, f"must have {length} entries, got {len(value)}")
    return [real(v, f"{key}[{i}]", **bounds) for i, v in enumerate(value)]


#: the largest seed: seeds are stored as 64-bit signed integers in every dataset
MAX_SEED = 2**63 - 1


def seed(value, key):
    """A master seed: an integer in 0 .. 2^63 - 1."""
    value = integer(value, key, minimum=0, maximum=None)
    if value > MAX_SEED:
        raise InputError(key, f"must be < 2^63 (it is stored as a 64-bit integer), got {value}")
    return value


def no_dates(value, key=""):
    """Refuse TOML dates and times anywhere in a parsed table (dvf uses none)."""
    if isinstance(value, (datetime.date, datetime.time)):
        raise InputError(key or "file", f"a TOML date or time ({value.isoformat()}) where dvf "
                         "expects a number, string, boolean, list or table")
    if isinstance(value, dict):
        for k, v in value.items():
            no_dates(v, f"{key}.{k}" if key else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            no_dates(v, f"{key}[{i}]")


def suggestion(name, allowed):
    """`` (did you mean X?)`` for the allowed name closest to a mistyped ``name``, or ''."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(a) for a in allowed], n=1, cutoff=0.7)
    return f" (did you mean {close[0]}?)" if close else ""


def no_unknown(mapping, allowed, prefix, why=""):
    """Refuse keys of ``mapping`` not in ``allowed`` (first one, sorted), suggesting the
    closest allowed key."""
    extra = sorted(set(mapping) - set(allowed))
    if extra:
        key = f"{prefix}.{extra[0]}" if prefix else extra[0]
        raise InputError(key, f"unknown or unused key{why}{suggestion(extra[0], allowed)}; "
                         f"allowed here: {', '.join(sorted(allowed))}")
