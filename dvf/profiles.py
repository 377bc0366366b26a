"""Initial velocity profiles, a registry by name, seeded per ensemble member.

Layer ``i = 1..N`` sits at ``x_i = (i - 1/2) d`` from plate A; ``L = N d``;
``xi_i`` are independent standard normal numbers. Every kind returns a
``(members, N)`` array; member ``k`` draws from its own random stream,
``numpy.random.SeedSequence(seed, spawn_key=(k,))`` (the ``k``-th child of
``SeedSequence(seed)``), or ``spawn_key=(p, k)`` for member ``k`` of grid point
``p`` of a sweep (:func:`member_seeds`, the one place this scheme is written),
so a member's profile does not depend on how many members are generated with it.

=============  ===============================================================
kind           formula (keys, defaults)
=============  ===============================================================
``graded``     ``v_i = mean + amplitude*(s_i**power - 1/2)``, ``s_i = (i-1)/(N-1)``;
               with ``random = true``, ``s`` is instead ``N`` sorted uniform
               draws (``seed``) and ``power`` is not used. Increasing in ``i``.
               (mean 0, amplitude 1 > 0, power 1, random false, seed 0)
``parabola``   ``v_i = mean - curvature*|x_i - center|**power`` on plate A's side
               of ``center``, ``curvature_b`` on plate B's side (docs/model.md E4).
               (mean 0, curvature required, curvature_b = curvature,
               center L/2, power 2)
``white``      ``v_i = mean + amplitude*xi_i`` (mean 0, amplitude 1, seed 0)
``random_walk``  ``W_i = sum_{k<=i} xi_k``; ``v_i = mean + amplitude*(W_i - <W>)``,
               centred so the profile's average is ``mean`` (roughness H = 1/2).
``fbm``        as ``random_walk`` with fractional Gaussian increments of Hurst
               exponent ``hurst`` in (0, 1) (exact, Davies-Harte circulant
               embedding); ``hurst = 0.5`` has the law of ``random_walk``.
``smooth``     ``v_i = mean + amplitude*G(x_i)``, ``G`` a stationary Gaussian
               field of unit variance and covariance ``exp(-dx**2/(2*correlation**2))``
               (``correlation`` a length, like ``width``), made by convolving
               white noise with ``exp(-x**2/correlation**2)``.
``values``     ``v_i = values[i-1]``, an explicit list of ``N`` numbers.
=============  ===============================================================
"""

from dataclasses import dataclass

import numpy as np

from . import validators
from .errors import InputError
from .registry import Registry

REQUIRED = object()


def member_seeds(seed, members, first=0, point=None):
    """Seed sequences of members ``first .. first+members-1`` of master ``seed``: the
    stream ``(k,)`` of member ``k`` of a scene, or ``(point, k)`` of member ``k`` of
    grid point ``point`` (flat index) of a sweep."""
    prefix = () if point is None else (int(point),)
    return [np.random.SeedSequence(seed, spawn_key=prefix + (int(k),))
            for k in range(first, first + members)]


def _positions(n, width):
    return (np.arange(n) + 0.5) * width


def _graded(p, n, width, seeds):
    if p["random"]:
        out = np.empty((len(seeds), n))
        for k, sq in enumerate(seeds):
            out[k] = np.sort(np.random.default_rng(sq).uniform(size=n))
    else:
        frac = np.arange(n) / (n - 1) if n > 1 else np.zeros(1)
        out = np.tile(frac ** p["power"], (len(seeds), 1))
    return p["mean"] + p["amplitude"] * (out - 0.5)


def _parabola(p, n, width, seeds):
    x = _positions(n, width)
    center = n * width / 2 if p["center"] is None else p["center"]
    cb = p["curvature"] if p["curvature_b"] is None else p["curvature_b"]
    dx = x - center
    curv = np.where(dx < 0, p["curvature"], cb)
    v = p["mean"] - curv * np.abs(dx) ** p["power"]
    return np.tile(v, (len(seeds), 1))


def _normals(seeds, n):
    out = np.empty((len(seeds), n))
    for k, sq in enumerate(seeds):
        out[k] = np.random.default_rng(sq).standard_normal(n)
    return out


def _white(p, n, width, seeds):
    return p["mean"] + p["amplitude"] * _normals(seeds, n)


def _centred_walk(p, steps):
    walk = np.cumsum(steps, axis=1)
    return p["mean"] + p["amplitude"] * (walk - walk.mean(axis=1, keepdims=True))


def _random_walk(p, n, width, seeds):
    return _centred_walk(p, _normals(seeds, n))


def fgn_eigenvalues(n, hurst):
    """Eigenvalues of the circulant embedding of fractional Gaussian noise of length ``n``."""
    k = np.arange(n, dtype=float)
    h2 = 2.0 * hurst
    gamma = 0.5 * (np.abs(k + 1) ** h2 - 2 * np.abs(k) ** h2 + np.abs(k - 1) ** h2)
    row = np.concatenate([gamma, gamma[-2:0:-1]])
    lam = np.fft.fft(row).real
    return np.clip(lam, 0.0, None)  # non-negative for fGn (Craigmile 2003); clip rounding


def _fbm(p, n, width, seeds):
    if n == 1:
        return np.full((len(seeds), 1), p["mean"])
    lam = fgn_eigenvalues(n, p["hurst"])
    size = lam.size
    steps = np.empty((len(seeds), n))
    for k, sq in enumerate(seeds):
        rng = np.random.default_rng(sq)
        z = rng.standard_normal(size) + 1j * rng.standard_normal(size)
        steps[k] = np.fft.fft(np.sqrt(lam / size) * z).real[:n]
    return _centred_walk(p, steps)


def _smooth(p, n, width, seeds):
    ell = p["correlation"] / width  # in layers
    half = int(np.ceil(5.0 * ell))
    x = np.arange(-half, half + 1, dtype=float)
    kernel = np.exp(-(x**2) / ell**2) if ell > 0 else np.array([1.0])
    kernel /= np.sqrt(np.sum(kernel**2))
    noise = _normals(seeds, n + 2 * half)
    from scipy.signal import fftconvolve  # here: scipy.signal costs 0.7 s to import

    field = fftconvolve(noise, kernel[None, :], mode="valid", axes=1)
    return p["mean"] + p["amplitude"] * field


def _values(p, n, width, seeds):
    return np.tile(np.asarray(p["values"], dtype=float), (len(seeds), 1))


def _num(**kw):
    return lambda v, key: validators.real(v, key, **kw)


_SEED = ("seed", validators.seed, 0)
_MEAN = ("mean", _num(), 0.0)
_AMP = ("amplitude", _num(minimum=0.0), 1.0)

@dataclass(frozen=True)
class Kind:
    """One profile kind: its ``generate(params, layers, width, seeds)`` and its keys
    ``((key, validator, default), ...)`` (``REQUIRED``: no default)."""

    name: str
    description: str
    generate: object
    keys: tuple


#: the profile kinds (``[profile] kind``)
KINDS = Registry("profile kind", (
    Kind("graded", "a monotone profile from plate A to B, fixed or randomly graded", _graded,
         (_MEAN, ("amplitude", _num(positive=True), 1.0), ("power", _num(positive=True), 1.0),
          ("random", validators.boolean, False), _SEED)),
    Kind("parabola", "one quadratic (or power-law) maximum, symmetric or not", _parabola,
         (_MEAN, ("curvature", _num(positive=True), REQUIRED),
          ("curvature_b", _num(positive=True), None), ("center", _num(), None),
          ("power", _num(positive=True), 2.0))),
    Kind("white", "independent Gaussian velocities, one per layer", _white, (_MEAN, _AMP, _SEED)),
    Kind("random_walk", "a Brownian profile (cumulative sum of white noise)", _random_walk,
         (_MEAN, _AMP, _SEED)),
    Kind("fbm", "fractional Brownian motion of Hurst exponent hurst", _fbm,
         (_MEAN, _AMP, _SEED,
          ("hurst", _num(minimum=0.0, maximum=1.0, strict_min=True), REQUIRED))),
    Kind("smooth", "a Gaussian field with a Gaussian correlation of length correlation",
         _smooth, (_MEAN, _AMP, _SEED, ("correlation", _num(positive=True), REQUIRED))),
    Kind("values", "the given velocities, one per layer", _values, (("values", None, REQUIRED),)),
))

#: the longest correlation of a smooth profile, in layers: its noise is made over the
#: stack and 5 correlation lengths either side (8 bytes each, per member)
MAX_CORRELATION_LAYERS = 10**7


def validate(table, layers, prefix="profile", width=None):
    """Check a ``[profile]`` table; return it complete with defaults.

    Raises :class:`InputError` naming the key for unknown kinds, unknown or
    unused keys, missing required keys and bad values (with ``width``, the layer
    width, also a smooth profile's correlation beyond what can be made).
    """
    validators.table(table, prefix)
    if "kind" not in table:
        raise InputError(f"{prefix}.kind", f"required; one of {', '.join(KINDS)}")
    kind = validators.choice(table["kind"], f"{prefix}.kind", tuple(KINDS))
    spec = KINDS[kind].keys
    allowed = {"kind"} | {name for name, _, _ in spec}
    validators.no_unknown(table, allowed, prefix, f" for profile kind {kind!r}")
    out = {"kind": kind}
    for name, check, default in spec:
        key = f"{prefix}.{name}"
        if name not in table:
            if default is REQUIRED:
                raise InputError(key, f"required for profile kind {kind!r}")
            out[name] = default
        elif name == "values":
            out[name] = validators.real_list(table[name], key, length=layers)
        else:
            out[name] = check(table[name], key)
    if kind == "graded":
        if out["random"] and "power" in table:
            raise InputError(f"{prefix}.power", "not used when random = true")
        if not out["random"] and "seed" in table:
            raise InputError(f"{prefix}.seed", "not used unless random = true")
    if kind == "fbm" and out["hurst"] >= 1.0:
        raise InputError(f"{prefix}.hurst", f"must be < 1, got {out['hurst']!r}")
    if kind == "smooth" and width is not None:
        ell = out["correlation"] / float(np.min(width))
        if not ell <= MAX_CORRELATION_LAYERS:
            raise InputError(f"{prefix}.correlation", f"{out['correlation']:g} m is "
                             f"{ell:.3g} layers; at most {MAX_CORRELATION_LAYERS:.0e} (the "
                             "field's noise spans 10 correlation lengths; a longer one is "
                             "a uniform profile over the stack)")
    return out


def generate(profile, layers, width, seeds):
    """Initial velocities ``(len(seeds), layers)`` of a validated profile table.

    ``seeds`` are :class:`numpy.random.SeedSequence` objects, one per member
    (see :func:`member_seeds`); deterministic kinds ignore them.
    """
    gen = KINDS[profile["kind"]].generate
    params = {k: v for k, v in profile.items() if k != "kind"}
    v = gen(params, layers, width, list(seeds))
    if not np.all(np.isfinite(v)):
        raise InputError("profile", "produced non-finite velocities (check its parameters)")
    return v
