"""``KEY=VALUE`` overrides from the command line, for scene and sweep files.

``dvf run scene.toml mu_d=0.35 profile.kind=random_walk`` and ``dvf sweep s.toml
grid.layers=[1000,2000] sweep.members=10``: each KEY is a dotted key of the file
(a nested table's key after its table's name), each VALUE a TOML value
(``0.35``, ``[1000, 2000]``, ``true``, ``"text"``), or a bare word taken as a
string (``random_walk``). The file with its overrides is then validated as one
file would be, and an error names the key.

A sweep keeps its overrides in the text it stores and hashes, as an ``[overrides]``
table appended to the file's text (:func:`sweep_text`), so that the dataset says
what ran and a resume with the same overrides is the same sweep, one with others a
different one.
"""

import copy
import json
import tomllib

from .errors import InputError

#: the table of a sweep's text that holds its command-line overrides
TABLE = "overrides"


def path(key):
    """The parts of a dotted TOML key (``profile.kind``, ``grid."profile.kind"``), or
    None where ``key`` is not one."""
    try:
        node = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        return None
    parts = []
    while isinstance(node, dict) and len(node) == 1:
        (part, node), = node.items()
        parts.append(part)
    return parts if node == 0 else None


def parse(items):
    """``[(key, value, toml_text), ...]`` of ``KEY=VALUE`` words (InputError naming a
    malformed one)."""
    out = []
    for item in items:
        key, sep, raw = str(item).partition("=")
        key = key.strip()
        if not sep or not key or path(key) is None:
            raise InputError(str(item), "an override is KEY=VALUE (a dotted key of the file, "
                             "for example mu_d=0.35 or profile.kind=white)")
        text = raw.strip()
        value = _value(text)
        parts = [part.strip() for part in text[1:-1].split(",")]
        if value is None and text.startswith("[") and text.endswith("]") and all(parts):
            # a list of bare words and values, [white,random_walk] or [white, 0.5]
            items = [_word(part) for part in parts]
            value = [v for v, _ in items]
            text = "[" + ", ".join(t for _, t in items) + "]"
        elif value is None:
            value, text = _word(text)
        out.append((key, value, text))
    _refuse_repeats(out)
    return out


def _value(text):
    """The value of a TOML value's text, or None where it is not one."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return None


def _word(text):
    """``(value, toml_text)`` of one override value: a TOML value, or a bare word taken as
    a string."""
    value = _value(text)
    return (text, json.dumps(text)) if value is None else (value, text)


def _refuse_repeats(pairs):
    """An InputError naming a key set twice (however it is spelled: ``profile.kind`` and
    ``"profile".kind``, ``grid.profile.kind`` and ``grid."profile.kind"`` are one key):
    which value was meant is not for dvf to guess, and a sweep's stored text could not
    hold both."""
    seen = {}
    for key, _, raw in pairs:
        parts = path(key)
        if parts[0] in ("grid", "zip") and len(parts) > 2:
            parts = [parts[0], ".".join(parts[1:])]
        if tuple(parts) in seen:
            raise InputError(key, f"set twice on the command line ({seen[tuple(parts)]} and "
                             f"{raw}): give it once")
        seen[tuple(parts)] = raw


def apply(table, pairs):
    """A copy of ``table`` with every ``(key, value, ...)`` of ``pairs`` set, dotted keys
    into nested tables (made where missing); a key through a value that is not a
    table is an InputError naming it."""
    out = copy.deepcopy(table)
    for key, value, *_ in pairs:
        node = out
        parts = path(key)
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise InputError(key, f"{'.'.join(parts[:depth + 1])} is a value, not a table: "
                                 "nothing in it can be set")
        node[parts[-1]] = value
    return out


def grid_keys(pairs):
    """``pairs`` with ``grid.a.b`` read as the grid key ``"a.b"`` (a grid holds lists of
    scene keys, never tables): ``grid.profile.kind=[...]`` means ``grid."profile.kind"``."""
    out = []
    for key, value, raw in pairs:
        parts = path(key)
        if parts[0] == "grid" and len(parts) > 2:
            key = "grid." + json.dumps(".".join(parts[1:]))
        out.append((key, value, raw))
    return out


def sweep_text(text, pairs):
    """The sweep text that records ``pairs``: the file's text with an ``[overrides]``
    table appended (the text itself where there are none)."""
    if not pairs:
        return text
    lines = [f"{json.dumps(key)} = {raw}" for key, _, raw in pairs]  # the key as given
    return text.rstrip("\n") + f"\n\n# set on the command line\n[{TABLE}]\n" + "\n".join(lines) + "\n"


def split_sweep(table):
    """A parsed sweep text without its ``[overrides]`` table, the overrides applied."""
    if TABLE not in table:
        return table
    table = dict(table)
    given = table.pop(TABLE)
    if not isinstance(given, dict):
        raise InputError(TABLE, "must be a table of dotted keys and values")
    return apply(table, [(str(k), v) for k, v in given.items()])
