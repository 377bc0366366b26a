"""Cluster and plug statistics of velocity profiles.

These are the observables of ``docs/formats.md`` computed from velocities alone, for
any solver. The exact solver computes the same numbers inside its kernel (it
knows its clusters); this module is the reference they are tested against and
what solvers without an explicit cluster structure use.

Definitions (``docs/model.md``):

* a *cluster* is a maximal run of layers with equal velocity (with a
  tolerance ``tol``: neighbouring layers within ``tol`` of each other);
* a *plug* is a cluster of two or more layers;
* an *extremal plug* is a plug whose velocity is a strict local extremum of
  the cluster velocities, a rough plate counting as a neighbour at rest and a
  smooth plate not counting (``docs/model.md``, E3 and E9). A plug with no neighbour at
  all (the whole stack between smooth plates) is not extremal.
"""

from dataclasses import dataclass

import numpy as np

from .jit import jit, jit_inline
from .registry import Registry


@dataclass(frozen=True)
class Observable:
    """One observable of the velocity profile at an output time.

    ``long_name`` is short (it labels plots); ``comment`` says exactly what is
    counted. ``column``: its column in the integer counts that kernels fill (see
    :func:`row_stats`), or None for the float observables (:data:`FLOAT_COLUMNS`: the
    mean extremal plug width and the largest plug's share of the section). The
    reference computation of every observable from a velocity row is :func:`cluster_stats`; the exact solver
    computes the same numbers in its kernel and is tested against it.
    """

    name: str
    long_name: str
    units: str
    dtype: str
    column: object
    comment: str = ""

    @property
    def description(self):
        """Its one-line description (the registry's shape): the short name."""
        return self.long_name

    @property
    def meta(self):
        """``(long_name, units, comment)``, the attributes of the stored variable."""
        return self.long_name, self.units, self.comment


#: columns of the integer counts (kernels write these indices)
CLUSTERS, PLUGS, MAX_WIDTH, EXTREMAL = 0, 1, 2, 3

#: every observable: the store, sweeps, solvers and fits read this, none repeats it
SCHEMA = (
    Observable("cluster_count", "number of clusters", "1", "int64", CLUSTERS,
               "clusters: maximal runs of layers moving together"),
    Observable("plug_count", "number of plugs", "1", "int64", PLUGS,
               "plugs: clusters of two or more layers"),
    Observable("max_plug_width", "widest plug width", "1", "int64", MAX_WIDTH,
               "width of the widest plug, in layers (0 if there is no plug)"),
    Observable("extremal_plug_count", "number of extremal plugs", "1", "int64", EXTREMAL,
               "plugs whose velocity is a strict local extremum of the cluster velocities "
               "(a rough plate counts as a neighbour at rest, a smooth plate not at all)"),
    Observable("extremal_plug_width", "mean extremal plug width", "1", "float64", None,
               "mean width of the extremal plugs, in layers (NaN if there is none)"),
    Observable("max_plug_area_fraction", "largest plug share of the section", "1", "float64",
               None, "the largest share of the cross-section that one plug covers: its width "
               "over N in a channel; shells a..b of a pipe cover (b^2 - (a-1)^2) / N^2 (0 if "
               "there is no plug)"),
)
#: the observables by name
BY_NAME = Registry("observable", SCHEMA)
#: columns of the float observables (the last axis of the kernels' ``floats`` arrays)
EXT_WIDTH, AREA_SHARE = 0, 1
FLOAT_COLUMNS = {"extremal_plug_width": EXT_WIDTH, "max_plug_area_fraction": AREA_SHARE}
N_FLOATS = len(FLOAT_COLUMNS)

#: names of the integer observables, in the order of their columns
COUNT_NAMES = tuple(o.name for o in sorted((o for o in SCHEMA if o.column is not None),
                                           key=lambda o: o.column))


@jit_inline
def add_cluster(width, share, v, has_l, left, has_r, right, n_plugs, max_w, n_ext, sum_ext,
                max_share):
    """Add a cluster of ``width`` layers covering ``share`` of the cross-section, at
    velocity ``v``, to the plug counts.

    ``left`` / ``right`` are the neighbouring cluster velocities, used only where
    ``has_l`` / ``has_r`` (a smooth plate is no neighbour; a rough one is at rest).
    Returns the updated ``(n_plugs, max_w, n_ext, sum_ext, max_share)``. Shared with the
    exact solver's kernel.
    """
    if width >= 2:
        n_plugs += 1
        max_w = max(max_w, width)
        max_share = max(max_share, share)
        # bitwise, not short-circuit: whether a plug is an extremum is as good as random,
        # and a branch on it was mispredicted about every other plug
        no_l = not has_l
        no_r = not has_r
        is_max = (no_l | (v > left)) & (no_r | (v > right))
        is_min = (no_l | (v < left)) & (no_r | (v < right))
        ext = np.int64((is_max | is_min) & (has_l | has_r))
        n_ext += ext
        sum_ext += ext * width
    return n_plugs, max_w, n_ext, sum_ext, max_share


@jit_inline
def put_counts(out, k, n_clusters, n_plugs, max_w, n_ext, sum_ext):
    """Write the counts of one profile into ``out[k]`` (its columns) and return the mean
    extremal plug width (NaN if none). Shared with the exact solver's kernel."""
    out[k, CLUSTERS] = n_clusters
    out[k, PLUGS] = n_plugs
    out[k, MAX_WIDTH] = max_w
    out[k, EXTREMAL] = n_ext
    return sum_ext / n_ext if n_ext > 0 else np.nan


@jit
def row_stats(v, rough_a, rough_b, tol, cum, out, k, floats):
    """Counts of profile ``v`` into ``out[k]`` (columns of :data:`COUNT_NAMES`) and its
    float observables into ``floats[k]`` (:data:`FLOAT_COLUMNS`); ``cum[i]`` is the share
    of the cross-section of layers ``1..i`` (:func:`section_cumulative`). Shared with the
    time-stepping kernel."""
    n = v.shape[0]
    n_clusters = 0
    n_plugs = 0
    max_w = 0
    n_ext = 0
    sum_ext = 0
    max_share = 0.0
    has_l = rough_a
    left = 0.0
    a = 0
    while a < n:
        b = a
        while b + 1 < n and abs(v[b + 1] - v[b]) <= tol:
            b += 1
        vc = v[a]
        has_r = True
        if b + 1 < n:
            vn = v[b + 1]
        else:
            vn = 0.0
            has_r = rough_b
        n_clusters += 1
        # a plug's share of the section, read only for plugs: most clusters early in a
        # run are single layers, and the read is the costly part of a cluster
        share = cum[b + 1] - cum[a] if b > a else 0.0
        n_plugs, max_w, n_ext, sum_ext, max_share = add_cluster(
            b - a + 1, share, vc, has_l, left, has_r, vn, n_plugs, max_w,
            n_ext, sum_ext, max_share)
        has_l = True
        left = vc
        a = b + 1
    floats[k, EXT_WIDTH] = put_counts(out, k, n_clusters, n_plugs, max_w, n_ext, sum_ext)
    floats[k, AREA_SHARE] = max_share


@jit
def _stats(v2, rough_a, rough_b, tol, cum, counts, floats):
    for k in range(v2.shape[0]):
        row_stats(v2[k], rough_a, rough_b, tol, cum, counts, k, floats)


def section_cumulative(n, geometry="channel"):
    """``cum[i]``, the share of the cross-section of layers ``1..i`` (``i = 0..N``): ``i /
    N`` in a channel, ``i^2 / N^2`` in a pipe (shell ``i`` covers ``(2i - 1) / N^2``).
    :func:`section_share` makes the same float operations for one plug."""
    i = np.arange(n + 1, dtype=float)
    fn = float(n)
    return i * i / (fn * fn) if geometry == "pipe" else i / fn


@jit_inline
def section_share(a, b, n, pipe):
    """``cum[b + 1] - cum[a]`` of :func:`section_cumulative` without the array: the share
    of the cross-section of layers ``a..b`` (0-based), bit for bit. The exact solver's
    kernel computes it for plugs only, so it need not keep ``cum`` (8 bytes a layer)."""
    fn = np.float64(n)
    hi = np.float64(b + 1)
    lo = np.float64(a)
    if pipe:
        n2 = fn * fn
        return hi * hi / n2 - lo * lo / n2
    return hi / fn - lo / fn


def cluster_stats(velocity, plate_a="rough", plate_b="rough", tol=0.0, geometry="channel"):
    """Count observables of velocity profiles.

    Parameters
    ----------
    velocity : array_like, shape (..., N)
        Layer velocities (m/s); the last axis runs from plate A to plate B.
    plate_a, plate_b : {"rough", "smooth"}
        Whether each plate counts as a neighbour at rest for extremal plugs.
    tol : float
        Neighbouring layers whose velocities differ by at most ``tol`` (m/s)
        belong to one cluster. 0 for the exact solver, whose plugs have exactly
        one velocity.
    geometry : {"channel", "pipe"}
        How the layers share the cross-section (``max_plug_area_fraction``).

    Returns
    -------
    dict of ndarray, each of shape (...)
        ``cluster_count``, ``plug_count``, ``max_plug_width`` (layers; 0 if
        there is no plug), ``extremal_plug_count`` (int64) and
        ``extremal_plug_width`` (mean width in layers, NaN if none; float) and
        ``max_plug_area_fraction`` (float).
    """
    v = np.asarray(velocity, dtype=float)
    if v.ndim == 0 or v.shape[-1] < 1:
        raise ValueError("velocity needs a last axis of at least one layer")
    if not np.all(np.isfinite(v)):
        raise ValueError("velocity contains NaN or inf")
    lead = v.shape[:-1]
    v2 = np.ascontiguousarray(v.reshape(-1, v.shape[-1]))
    counts = np.zeros((v2.shape[0], len(COUNT_NAMES)), np.int64)
    floats = np.zeros((v2.shape[0], N_FLOATS))
    _stats(v2, plate_a == "rough", plate_b == "rough", float(tol),
           section_cumulative(v.shape[-1], geometry), counts, floats)
    return {name: values.reshape(lead) for name, values in by_name(counts, floats).items()}


def by_name(counts, floats):
    """The schema's observables as ``name -> array`` from the integer ``counts`` (their
    columns on the last axis) and the float observables ``floats`` (:data:`FLOAT_COLUMNS`
    on the last axis)."""
    return {obs.name: floats[..., FLOAT_COLUMNS[obs.name]] if obs.column is None
            else counts[..., obs.column] for obs in SCHEMA}
