"""What theory predicts for a grid point, set beside the measurements by :mod:`.fit`.

The exact results (E1-E12) are stated in ``docs/model.md``; here each is a
function of a scene:

* :func:`predictions`: growth exponents of extremal plugs, E4 on parabola
  profiles (``1/(p+1)``, and on quadratic maxima the prefactor ``w^3/t``
  against ``12 lambda / C`` and the paper's ``2 lambda / (3 C)``) and E9 on
  self-affine profiles (``1/(1+H)``);
* :func:`e2_prediction` (and :func:`e2_times`): E2, the time a graded channel takes to
  become one plug, and why there is none where its assumptions fail;
* :func:`incline_onset`: E8, the layers that go first on an incline from rest;
* :func:`incline_flow` (with :func:`incline_regime`, :func:`incline_boundaries`) and
  :func:`bagnold`: E10, mu(I) friction on an incline, with a free surface or a lid;
* :func:`relaxation_rate`: E11, how fast a flow near its steady state relaxes to it;
* :func:`pipe_graded` (with :func:`pipe_wall_slides`): E12(c), the time a graded pipe
  flow takes to become one plug;
* :func:`growth_reason` and :func:`convergence_reason`: why a grid point has no growth
  fit or no median convergence time (docs/model.md, "Plugs under mu(I)").
"""

from dataclasses import dataclass

import numpy as np

from .. import profiles


def _channel(scene):
    return scene.plate_a == "rough" and scene.plate_b == "rough" and scene.tilt == 0.0


def predictions(scene, observable):
    """What the exact results of ``docs/model.md`` predict for a grid point (NaN where
    they predict nothing)."""
    prof = scene.profile
    kind = prof["kind"]
    out = {"beta_predicted": np.nan, "prefactor_predicted": np.nan, "prefactor_paper": np.nan}
    if scene.friction != "constant":  # E1-E9 are results of constant friction
        return out
    if scene.geometry != "channel":  # not derived for a pipe (docs/model.md, E12)
        return out
    extremal = observable in ("extremal_plug_width", "extremal_plug_spacing")
    if kind == "parabola" and observable == "extremal_plug_width":
        out["beta_predicted"] = 1.0 / (prof["power"] + 1.0)
        if prof["power"] == 2.0:
            mid = scene.layers // 2
            rho = scene.mass[min(mid, scene.layers - 1)] / scene.width
            lam = float(scene.mu_d[mid] * scene.pressure[mid] / rho)
            cl = prof["curvature"]
            cr = cl if prof["curvature_b"] is None else prof["curvature_b"]
            out["prefactor_predicted"] = 3.0 * lam * (cl ** -0.5 + cr ** -0.5) ** 2
            if cl == cr:
                out["prefactor_paper"] = 2.0 * lam / (3.0 * cl)
    elif extremal and kind in ("white", "random_walk", "fbm"):
        hurst = {"white": -0.5, "random_walk": 0.5}.get(kind, prof.get("hurst"))
        out["beta_predicted"] = 1.0 / (1.0 + hurst)
    return out


def incline_onset(scene):
    """docs/model.md E8 for an incline from rest (plate A smooth, plate B rough, uniform
    layers and mu_s): ``(k*, n predicted, n of the paper, whether the rest holds)``;
    None otherwise."""
    prof = scene.profile
    v0 = np.asarray(prof.get("values") or [1.0])
    if (scene.friction != "constant" or scene.plate_a != "smooth" or scene.plate_b != "rough"
            or scene.tilt <= 0.0 or prof["kind"] != "values" or np.any(v0 != 0.0) or np.ptp(scene.mass) > 0
            or np.ptp(scene.mu_s[1:]) > 0):
        return None
    a = np.radians(scene.tilt)
    mu_s, P = float(scene.mu_s[1]), float(scene.pressure[0])  # P: at the free top
    denom = scene.mass[0] * scene.gravity * (np.cos(a) - mu_s * np.sin(a))
    kstar = mu_s * P / denom if denom > 0 else np.inf
    if kstar >= scene.layers:
        return kstar, 0, 0, 1
    n = int(np.floor(kstar) + 1) if scene.onset == "shallowest" else scene.layers
    # the stack below the first plug holds iff (k - n) m g cos a + mu_d P_n <= mu_s P_k
    # for every deeper interface k (plate B included)
    k = np.arange(n + 1, scene.layers + 1)
    load = (k - n) * scene.mass[0] * scene.gz + scene.mu_d[n] * scene.pressure[n]
    holds = int(np.all(load <= scene.mu_s[k] * scene.pressure[k])) if k.size else 1
    return kstar, n, int(np.ceil(kstar)), holds


def top_cluster(v):
    """Layers of the cluster next to plate A moving with layer 1 (0 if layer 1 is at rest)."""
    if v[0] == 0.0:
        return 0
    n = 1
    while n < v.size and v[n] == v[0]:
        n += 1
    return n


def e2_times(scene, seeds):
    """The convergence time of a graded profile, per member (:func:`e2_prediction`), or
    None where there is none."""
    return e2_prediction(scene, seeds)[0]


def e2_prediction(scene, seeds):
    """``(times, why)``: the convergence time of a graded profile, per member: E2, eq. (8),
    in a channel, ``rho d / (2 mu_d P) * sum_m (v0_m - v0_1)``, or E12(c) in a pipe
    (:func:`pipe_graded`). ``times`` is None unless the point is a graded profile of
    constant friction with uniform layers and ``mu_d P``, in a channel whose layers all
    move faster than the plates until the stack is one plug, or in a pipe whose wall the
    flow slides on throughout; ``why`` says which of these last two a graded point of
    uniform layers misses ('' where it holds, or where E2 is not about the point at
    all). ``seeds``: the members' seed sequences (:func:`dvf.profiles.member_seeds`)."""
    pipe = scene.geometry == "pipe"
    cd = (scene.mu_d * scene.pressure)[1 if pipe else 0:]  # (a pipe's axis has none)
    m = scene.mass / (2.0 * np.arange(1, scene.layers + 1) - 1.0 if pipe else 1.0)
    if (scene.friction != "constant" or scene.profile["kind"] != "graded"
            or np.ptp(cd) > 1e-12 * cd[0] or np.ptp(m) > 1e-12 * m[0]):
        return None, ""
    v0 = profiles.generate(scene.profile, scene.layers, scene.width, seeds)
    if pipe:
        times = pipe_graded(scene, v0)
        why = "" if times is not None or scene.layers < 2 else (
            "no E12c time: the flow does not slide on the pipe wall throughout (E12c needs "
            "every shell moving forward and g at least the hardest pull on the clusters "
            "at the wall)")
        return times, why
    if not _channel(scene):
        return None, ""
    times = m[0] / (2.0 * cd[0]) * np.sum(v0 - v0[:, :1], axis=1)
    # E2's plate A pulls layer 1 back, which needs it faster than the plates (at rest)
    # until it joins the plug at T; free fall keeps it so unless g < 0
    slow = v0[:, 0] + min(scene.gz, 0.0) * times <= 0.0
    if slow.any():
        return None, (f"no E2 time: layer 1 is not faster than the plates until the stack "
                      f"is one plug in {int(slow.sum())} of {slow.size} members (E2 needs "
                      "every layer moving faster than the plates; a slower layer 1 is "
                      "pushed forward by plate A and nucleates a second plug)")
    return times, ""


def pipe_graded(scene, v0):
    """E12(c): the convergence time of monotone profiles ``v0`` (members, N) in a pipe,
    ``T = max_j t_j`` over the interfaces ``j = 1..N-1`` with ``S_j = sum_(k<=j) m_k (v0_k -
    mean)``, ``t_j = -S_j / (c_j + c_N W_j / M)`` where the inner shells are slower
    (``S_j < 0``) and ``S_j / (c_j - c_N W_j / M)`` where they are faster (``c`` the
    dynamic capacities, ``W_j`` the mass of shells 1..j, ``M`` the total). It holds while
    the flow slides on the wall, which :func:`pipe_wall_slides` makes sure of; None
    otherwise (or for a single shell, which is one plug from the start)."""
    v0 = np.atleast_2d(np.asarray(v0, dtype=float))
    n = scene.layers
    if n < 2 or not pipe_wall_slides(scene, v0):
        return None
    m, c = scene.mass, scene.dynamic_capacity
    total = m.sum()
    mean = v0 @ m / total
    inner = np.cumsum(m)[:-1]
    s = np.cumsum(m * (v0 - mean[:, None]), axis=1)[:, :-1]
    pull = c[n] * inner / total
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(s < 0.0, -s / (c[1:n] + pull), s / (c[1:n] - pull))
    return np.max(np.where(s == 0.0, 0.0, t), axis=1)


def pipe_wall_slides(scene, v0):
    """Whether every member of ``v0`` slides on the pipe wall until it is one plug: it
    moves forward everywhere (``v0 > 0``) and no cluster that touches the wall can slow
    down. The hardest pull on a cluster of shells a..N is the wall's and its inner
    neighbour's, ``(c_N + c_(a-1)) / (m_a + ... + m_N)``; ``g`` must be at least its
    largest (for uniform shells, the outer shell's: ``2 mu_d P / (rho d)``)."""
    n = scene.layers
    c = scene.dynamic_capacity
    outer = np.cumsum(scene.mass[::-1])[::-1]  # mass of shells a..N, a = 1..N
    pull = np.max((c[n] + c[:n]) / outer)
    return bool(scene.plate_b == "rough" and np.all(np.asarray(v0) > 0.0)
                and scene.gz >= pull)


def _mui_incline(scene):
    """mu(I) friction on an incline: plate A smooth on top, plate B rough below."""
    return (scene.friction == "mu_of_i" and scene.plate_a == "smooth"
            and scene.plate_b == "rough" and scene.tilt > 0.0)


def _incline_loads(scene, theta=None):
    """An incline's steady shear ``q_j`` and normal pressure ``P_j`` at interfaces
    ``0..N`` (``theta``: another slope from horizontal, degrees, for the scene's layers;
    default the scene's own). Plate A is smooth, so in a steady state each interface
    carries the weight component along the slope of the layers above it."""
    if theta is None:
        return (np.concatenate([[0.0], np.cumsum(scene.body_force)]),
                np.asarray(scene.pressure, dtype=float))
    th = np.radians(theta)
    weight = np.concatenate([[0.0], np.cumsum(scene.mass * scene.gravity)])
    return weight * np.sin(th), scene.pressure[0] + weight * np.cos(th)


def stress_ratio(scene, theta=None):
    """``r_j = q_j / P_j`` at interfaces ``0..N`` of an incline in a steady state: the
    friction coefficient interface ``j`` must supply (``W_j sin(theta) / (P + W_j
    cos(theta))`` for uniform layers, ``W_j`` the weight above ``j``; 0 at the free
    surface). With a lid (``P > 0``) it rises with depth towards ``tan(theta)``."""
    q, p = _incline_loads(scene, theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0.0, q / p, 0.0)


@dataclass(frozen=True)
class InclineFlow:
    """What a mu(I) incline tends to (docs/model.md, E10 and its generalisation to a lid).

    ``regime``: ``"arrest"`` (``r_j <= mu_s`` at every interface: the steady state is
    rest), ``"steady"`` (``r_j < mu_2`` everywhere and ``r_j > mu_s`` somewhere) or
    ``"accelerating"`` (``r_j >= mu_2`` somewhere: no steady state); ``ratio`` the
    stress ratios :func:`stress_ratio`, ``inertial`` the steady inertial number of
    each interface (0 where it sticks: the stuck cap of a lid, or everywhere at
    arrest), ``velocity`` the steady profile (None when accelerating) and
    ``marginal`` whether some interface sits exactly at ``mu_s`` or ``mu_2`` (a
    boundary of the regimes)."""

    regime: str
    ratio: np.ndarray
    inertial: np.ndarray
    velocity: object
    marginal: bool


def incline_flow(scene, theta=None):
    """The steady state of a mu(I) incline for any plate-A pressure ``P >= 0``, or None
    where the scene is not such an incline (mu(I), plate A smooth, plate B rough,
    tilt > 0). ``theta``: another slope (degrees from horizontal) for the same layers.

    In a steady state every layer's forces balance, so interface ``j`` carries
    ``q_j = r_j P_j``. Where ``r_j < mu_s`` sliding would need ``mu(I) < mu_s``: it
    sticks. Where ``mu_s < r_j < mu_2`` it slides at the ``I_j`` with ``mu(I_j) = r_j``,
    ``I_j = i_0 (r_j - mu_s) / (mu_2 - r_j)``, so its slip is ``I_j`` times the slip at
    ``I = 1`` (:attr:`dvf.Scene.inertial_scale`), and layer ``i`` moves at the sum of
    the slips from plate B up to it. Where ``r_j >= mu_2`` no slip is enough: the flow
    accelerates without bound (at ``r_j = mu_2`` exactly, as ``sqrt(t)``)."""
    if not _mui_incline(scene):
        return None
    ratio = stress_ratio(scene, theta)
    mu_s, mu_2 = scene.mu_s, scene.mu_2
    inner = np.arange(ratio.size) > 0  # interface 0 is the free surface
    marginal = bool(np.any(inner & ((ratio == mu_s) | (ratio == mu_2))))
    if np.any(inner & (ratio >= mu_2)):
        return InclineFlow("accelerating", ratio, np.full(ratio.size, np.nan), None, marginal)
    sliding = inner & (ratio > mu_s)
    inertial = np.zeros(ratio.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        inertial[sliding] = (scene.i_0 * (ratio - mu_s) / (mu_2 - ratio))[sliding]
    scale = np.asarray(scene.inertial_scale if theta is None else
                       scene.inertial_scale_at(_incline_loads(scene, theta)[1]), dtype=float)
    slip = inertial * scale  # slip across interface j: layer j over layer j + 1
    velocity = np.cumsum(slip[1:][::-1])[::-1]
    return InclineFlow("steady" if sliding.any() else "arrest", ratio, inertial, velocity,
                       marginal)


def steady_incline(scene):
    """The steady profile of a mu(I) incline in its steady regime (:func:`incline_flow`),
    velocities of layers ``1..N``; None in the other regimes and elsewhere."""
    flow = incline_flow(scene)
    return flow.velocity if flow is not None and flow.regime == "steady" else None


def bagnold(scene):
    """E10, the steady flow of mu(I) friction down an incline with a free surface:
    ``(I_theta, velocities)``, or None unless the scene is an incline with plate A
    smooth and ``P = 0``, a rough plate B, uniform layers and coefficients, and
    ``mu_s < tan(theta) < mu_2`` (``theta = 90 - tilt``, the slope from horizontal).
    Steady sliding needs ``mu(I_j) = tan(theta)`` at every interface, so ``I_theta = i_0
    (tan(theta) - mu_s) / (mu_2 - tan(theta))``, and layer ``i`` moves at ``I_theta
    sqrt(d g cos(theta)) sum_(k=i..N) sqrt(k)`` (with the grain scale of
    :attr:`dvf.Scene.inertial_scale`, times ``(d / d_g) sqrt(phi)``). It is
    :func:`incline_flow` where no interface sticks."""
    if (not _mui_incline(scene) or scene.pressure[0] != 0.0 or np.ptp(scene.mass) > 0
            or np.ptp(scene.mu_s[1:]) > 0 or np.ptp(scene.mu_2[1:]) > 0
            or np.ptp(scene.i_0[1:]) > 0):
        return None
    theta = 90.0 - scene.tilt
    if not scene.mu_s[-1] < np.tan(np.radians(theta)) < scene.mu_2[-1]:
        return None
    return _bagnold_at(scene, theta)


def _bagnold_at(scene, theta):
    """E10 with the scene's coefficients, layers and width at a slope of ``theta``
    degrees (``mu_s < tan(theta) < mu_2``, ``P = 0``): ``(I_theta, velocities)``."""
    slope = np.tan(np.radians(theta))
    mu_s, mu_2, i_0 = float(scene.mu_s[-1]), float(scene.mu_2[-1]), float(scene.i_0[-1])
    i_theta = i_0 * (slope - mu_s) / (mu_2 - slope)
    k = np.sqrt(np.arange(1, scene.layers + 1, dtype=float))
    grain = (scene.width / scene.grain_size) * np.sqrt(scene.solid_fraction)
    return i_theta, i_theta * grain * np.sqrt(
        scene.width * scene.gravity * np.cos(np.radians(theta))) * np.cumsum(k[::-1])[::-1]


def incline_surface(scene, thetas):
    """The steady surface velocity (m/s) of :func:`incline_flow` at each slope of
    ``thetas`` (degrees) with the layers, coefficients and lid of ``scene``: 0 where the
    flow arrests, NaN where it accelerates."""
    out = np.full(len(thetas), np.nan)
    for k, theta in enumerate(thetas):
        flow = incline_flow(scene, theta)
        if flow.regime != "accelerating":
            out[k] = flow.velocity[0]
    return out


def incline_boundaries(scene):
    """The slopes (degrees from horizontal) where a mu(I) incline of ``scene``'s layers,
    coefficients and lid passes from arrest to steady flow and from steady flow to
    acceleration: where the largest ``r_j - mu_s`` and ``r_j - mu_2`` cross 0 (each
    ``r_j`` rises with the slope). ``atan(mu_s)`` and ``atan(mu_2)`` for ``P = 0`` and
    uniform coefficients; a lid moves both up. NaN where a boundary is not below 90."""
    from scipy.optimize import brentq

    inner = slice(1, None)

    def excess(theta, mu):
        return float(np.max(stress_ratio(scene, theta)[inner] - mu[inner]))

    out = []
    for mu in (scene.mu_s, scene.mu_2):
        top = 90.0 - 1e-9
        if excess(top, mu) <= 0.0:
            out.append(np.nan)
        elif excess(0.0, mu) > 0.0:
            out.append(0.0)
        else:
            out.append(brentq(excess, 0.0, top, args=(mu,), xtol=1e-12))
    return tuple(out)


def prediction_note(scene):
    """What a grid point's growth predictions (E4, E9) assume that its scene does not hold
    ('' where it holds all): both rest on the flow's scale invariance, which needs uniform
    layers and ``mu_d P`` between them, and with [packing] at work they are the
    predictions of uniform friction, K = 0. The prediction stays beside the measurement
    as the reference the scene departs from, and this says so."""
    from .. import packing

    notes = []
    m = np.asarray(scene.mass, dtype=float)
    cd = np.asarray(scene.mu_d * scene.pressure, dtype=float)
    inner = cd[1:-1] if cd.size > 2 else cd  # between layers (the plates' are apart)
    uneven = []
    if np.ptp(m) > 1e-9 * np.abs(m).max():
        uneven.append(f"the layers' mass per area runs from {m.min():.3g} to {m.max():.3g} "
                      "kg m-2")
    if inner.size and np.ptp(inner) > 1e-9 * np.abs(inner).max():
        uneven.append(f"mu_d P runs from {inner.min():.3g} to {inner.max():.3g} Pa"
                      + (" (the weight loads the deeper interfaces)" if scene.tilt != 0.0
                         and scene.gravity != 0.0 else ""))
    if uneven:
        notes.append("beta_predicted is derived for uniform layers and mu_d P (the flow's "
                     "scale invariance); here " + " and ".join(uneven) + ", outside that "
                     "derivation: a difference may be the gradient's effect")
    if scene.packing is not None and not packing.inert(scene):
        p = scene.packing
        low, high = float(p.phi_0.min() - p.phi_c), float(p.phi_0.max() - p.phi_c)
        start = f"= {low:.3g}" if f"{low:.3g}" == f"{high:.3g}" else f"from {low:.3g} to {high:.3g}"
        notes.append(f"beta_predicted is for uniform friction (K = 0); here friction follows "
                     f"the packing (K = {p.dilatancy:g}, phi_0 - phi_c {start}), outside that "
                     "derivation: a difference measures the packing's effect")
    return "; ".join(notes)


def growth_reason(scene):
    """Why plug growth is not fitted at a grid point ('' where it is): on a mu(I) incline
    the flow arrests, shears steadily or accelerates (:func:`incline_flow`); plugs do not
    grow there by catch-up, and E4 and E9 are results of constant friction."""
    if _mui_incline(scene):
        return ("a mu(I) incline: the flow arrests, shears steadily or accelerates, and "
                "plugs do not grow by catch-up (E4, E9 are results of constant friction)")
    return ""


def convergence_reason(scene, T, regime=None):
    """Why the median convergence time of a grid point is NaN ('' where it is not):
    ``T`` the members' convergence times (NaN where not one cluster by ``t_end``),
    ``regime`` the predicted mu(I) incline regime, if any (docs/model.md, "Plugs under
    mu(I)" and the three regimes)."""
    T = np.asarray(T, dtype=float)
    late = int(np.sum(~np.isfinite(T)))
    if T.size == 0 or 2 * late < T.size:
        return ""
    if regime in ("steady", "accelerating"):
        return (f"the flow is predicted {regime}: some interface slides for ever, so the "
                "stack never becomes one cluster")
    why = f"{late} of {T.size} members are not one cluster by t_end"
    if scene.friction == "mu_of_i":
        why += (" (under mu(I) a stack sliding on a rough plate is one plug only at small "
                "slips, near rest: docs/model.md, \"Plugs under mu(I)\")")
    return why + "; a longer run.t_end may give the median"


def incline_regime(scene):
    """mu(I) on an incline: ``"arrest"``, ``"steady"`` or ``"accelerating"`` (the regime
    of :func:`incline_flow`, for any plate-A pressure); None where the scene is not such
    an incline."""
    flow = incline_flow(scene)
    return None if flow is None else flow.regime


def relaxation_rate(scene):
    """E11: the rate (1/s) at which a flow near the steady state of :func:`incline_flow`
    relaxes to it, or None where there is no steady flow or an interface sits exactly at
    ``mu_s`` (where it may stick or slip, and the flow is not linear). Near the steady
    state a small change of the slip at a sliding interface changes its force by ``w_j =
    P_j mu'(I_j) / s_j`` times that change (``s_j`` the slip at ``I = 1``, ``mu'(I) =
    (mu_2 - mu_s) i_0 / (I + i_0)^2``; ``sqrt(rho P_j) mu'(I_theta)`` for E10), and stuck
    interfaces stay stuck, so the layers they join move as one. The deviation obeys ``M
    dv/dt = -K v`` over those blocks, ``K = D^T diag(w) D`` tridiagonal, and decays at
    last at the smallest eigenvalue of ``M^-1 K``."""
    from scipy.linalg import eigh_tridiagonal

    flow = incline_flow(scene)
    if flow is None or flow.regime != "steady" or flow.marginal:
        return None
    sliding = flow.inertial > 0.0
    sliding[0] = False
    mu_s, mu_2, i_0 = scene.mu_s, scene.mu_2, scene.i_0
    with np.errstate(divide="ignore", invalid="ignore"):
        w = scene.pressure * (mu_2 - mu_s) * i_0 / (flow.inertial + i_0) ** 2 / \
            scene.inertial_scale
    # blocks of layers joined by stuck interfaces: a sliding interface j (1..N-1) ends a
    # block after layer j; the bottom block slides on plate B, or is held by it
    cuts = np.nonzero(sliding[1:-1])[0] + 1
    mass = np.add.reduceat(np.asarray(scene.mass, dtype=float), np.r_[0, cuts])
    links = w[cuts]  # between consecutive blocks
    if sliding[-1]:
        below, between = np.r_[links, w[-1]], links
    else:
        mass, below, between = mass[:-1], links, links[:-1]
    if mass.size == 0:
        return None
    diag = (np.r_[0.0, between] + below) / mass
    off = -between / np.sqrt(mass[:-1] * mass[1:])
    return float(eigh_tridiagonal(diag, off, eigvals_only=True, select="i",
                                  select_range=(0, 0))[0])


#: the first zero of the Bessel function J_(-1/3) (E11's continuum limit)
J_MINUS_THIRD = 1.8663508588738948


def relaxation_continuum(scene):
    """E11's limit of many layers: ``N^(3/2) / (mu'(I_theta) sqrt(g cos(theta) / d) (3 j
    / 4)^2)``, ``j`` the first zero of ``J_(-1/3)``, or None where E10 does not apply.
    In the continuum the deviation obeys ``dv/dt = mu' d sqrt(g cos(theta)) d/dz (sqrt(z)
    dv/dz)`` with no stress at the free surface ``z = 0`` and ``v = 0`` at ``z = h``;
    its slowest mode is ``z^(1/4) J_(-1/3)((4/3) sqrt(k) z^(3/4))``."""
    bag = bagnold(scene)
    if bag is None:
        return None
    mu_s, mu_2, i_0 = float(scene.mu_s[-1]), float(scene.mu_2[-1]), float(scene.i_0[-1])
    slope = (mu_2 - mu_s) * i_0 / (bag[0] + i_0) ** 2
    theta = np.radians(90.0 - scene.tilt)
    grain = (scene.grain_size / scene.width) / np.sqrt(scene.solid_fraction)
    rate = slope * grain * np.sqrt(scene.gravity * np.cos(theta) / scene.width) * \
        (0.75 * J_MINUS_THIRD) ** 2 * scene.layers ** -1.5
    return float(1.0 / rate)


def relaxation_time_implicit(rate, dt):
    """E11 under implicit Euler steps of ``dt``: each step divides the deviation by ``1 +
    dt * rate``, so it decays in ``dt / ln(1 + dt * rate)``, ``1 / rate`` as ``dt -> 0``
    (first order: ``1 / rate + dt / 2 + O(dt^2)``)."""
    return dt / np.log1p(dt * rate)
