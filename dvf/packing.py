"""Friction that follows the local packing (``docs/model.md``, "Friction that follows the
packing"): a scene's ``[packing]`` table, validated, and the exact results its runs are
tested against.

Each interface ``j`` with friction carries a solid fraction ``phi_j``. While it slips,
``d phi_j / dt = -phi_j gamma_j K (phi_j - phi_eq)`` with ``gamma_j = |dv_j| / d`` the shear
rate, ``K`` the dilatancy constant and ``phi_eq`` the critical packing (``phi_c``; with
mu(I) ``phi_c - a I_j``), and every coefficient of the interface is raised by ``K (phi_j -
phi_eq)``. Interfaces without friction (a smooth plate, ``mu_s = 0``; with mu(I) also
one without pressure, which has no inertial number) keep ``phi_0``.
"""

from dataclasses import dataclass

import numpy as np

from . import validators
from .errors import InputError

#: keys of ``[packing]``: the initial solid fraction (a number or N+1 values), the
#: critical one, the dilatancy constant K, and mu(I)'s slope of phi_eq in I
KEYS = ("phi_0", "phi_c", "dilatancy", "a")


@dataclass(frozen=True)
class Packing:
    """A scene's packing law: ``phi_0`` per interface (N+1), ``phi_c``, ``dilatancy`` (K)
    and ``a`` (mu(I) scenes; 0 otherwise)."""

    phi_0: np.ndarray
    phi_c: float
    dilatancy: float
    a: float = 0.0


def _fraction(value, key):
    """A solid fraction: a number strictly between 0 and 1."""
    x = validators.real(value, key, positive=True)
    if x >= 1.0:
        raise InputError(key, f"must be < 1 (a solid fraction), got {x!r}")
    return x


def read(table, n, law, mu_s, mu_d):
    """The :class:`Packing` of a scene's ``[packing]`` table, validated: ``n`` layers,
    ``law`` the friction law, ``mu_s`` and ``mu_d`` the coefficients per interface (0
    where an interface has no friction).

    Between ``phi_0`` and ``phi_eq`` the packing relaxes monotonically, so the lowest
    coefficient it can give is ``mu + K (min(phi_0, phi_c) - phi_c)`` with ``mu`` the
    dynamic coefficient (constant friction) or mu(I)'s static one at rest: it is
    refused up front where it would be negative."""
    validators.table(table, "packing")
    allowed = KEYS if law == "mu_of_i" else KEYS[:3]
    if law != "mu_of_i" and "a" in table:
        raise InputError("packing.a", 'only used with friction.law = "mu_of_i" (phi_eq = '
                         "phi_c - a I); constant friction has no I")
    validators.no_unknown(table, allowed, "packing")
    for key in KEYS[:3]:
        if key not in table:
            raise InputError(f"packing.{key}", "required in [packing]")
    listed = isinstance(table["phi_0"], (list, tuple))
    if listed:
        if len(table["phi_0"]) != n + 1:
            raise InputError("packing.phi_0", f"must have {n + 1} entries (one per interface, "
                             f"0..N), got {len(table['phi_0'])}")
        phi_0 = np.array([_fraction(x, f"packing.phi_0[{j}]")
                          for j, x in enumerate(table["phi_0"])])
    else:
        phi_0 = np.full(n + 1, _fraction(table["phi_0"], "packing.phi_0"))
    phi_c = _fraction(table["phi_c"], "packing.phi_c")
    k = validators.real(table["dilatancy"], "packing.dilatancy", minimum=0.0)
    a = validators.real(table.get("a", 0.0), "packing.a", minimum=0.0)
    lowest = (mu_d if law == "constant" else mu_s) + k * (np.minimum(phi_0, phi_c) - phi_c)
    bad = np.nonzero((mu_s > 0.0) & (lowest < 0.0))[0]
    if bad.size:
        j = int(bad[0])
        which = "mu_d" if law == "constant" else "mu_s"
        raise InputError("packing.dilatancy", f"{which} + K (phi - phi_c) reaches "
                         f"{lowest[j]:.4g} at interface {j} as phi relaxes from phi_0 = "
                         f"{phi_0[j]:g} to phi_c = {phi_c:g}: friction cannot be negative; "
                         "lower the dilatancy K or raise phi_0")
    return Packing(phi_0=phi_0, phi_c=phi_c, dilatancy=k, a=a)


def frictional(scene):
    """The interfaces whose packing a run of ``scene`` follows: those with friction
    (``mu_s > 0``: not a smooth plate); with mu(I) only where the pressure is positive,
    since an interface without pressure has no inertial number (nor friction)."""
    on = np.asarray(scene.mu_s) > 0.0
    if scene.friction == "mu_of_i":
        on &= np.asarray(scene.pressure) > 0.0
    return on


def inert(scene):
    """Whether the packing of ``scene`` can change nothing: K = 0, or every interface it
    follows at ``phi_c`` with phi_eq = phi_c (constant friction, or mu(I) with ``a = 0``)."""
    p = scene.packing
    if p is None or p.dilatancy == 0.0:
        return True
    return p.a == 0.0 and bool(np.all(p.phi_0[frictional(scene)] == p.phi_c))


def along_strain(phi_0, phi_eq, dilatancy, strain):
    """The solid fraction after the accumulated shear strain ``strain`` at a constant
    ``phi_eq``: ``phi_eq / (1 - (1 - phi_eq / phi_0) exp(-K phi_eq strain))`` (with ``u =
    1 / phi``, ``du / d strain = K (1 - phi_eq u)``)."""
    decay = np.exp(-dilatancy * phi_eq * np.asarray(strain, dtype=float))
    return phi_eq / (1.0 - (1.0 - phi_eq / phi_0) * decay)
