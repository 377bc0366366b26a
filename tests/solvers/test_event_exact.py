"""The exact solver against every exact result of docs/model.md ("Exact results") that it covers.

Tolerances are stated per test. Indexing in the solver output: interface ``j``
lies between layers ``j`` and ``j+1`` (1-based), as in docs/model.md.
"""

import math

import numpy as np
import pytest

import dvf
from helpers import channel, solve, values

G = 9.81


# --- E1: rigid plug ------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_e1_rigid_plug_acceleration_and_internal_forces(n):
    """dV/dt = g - 2 mu_d P/(rho L); q_k = mu_d P (1 - 2k/N). Relative tolerance 1e-12."""
    d, rho, p, mu_d = 0.02, 3.0, 2.0, 0.3
    times = [0.0, 0.01, 0.05, 0.1]
    scene = channel(n, values([4.0] * n), width=d, density=rho, pressure=p, mu_d=mu_d,
                    mu_s=0.6, run={"t_end": 0.1, "times": times})
    sc, res = solve(scene, forces=True)
    accel = G - 2 * mu_d * p / (rho * n * d)
    expected = 4.0 + accel * np.array(times)
    v = res.velocity[0]
    assert np.all(v == v[:, :1])  # one velocity per cluster, exactly
    np.testing.assert_allclose(v[:, 0], expected, rtol=1e-12)
    k = np.arange(n + 1)
    q_expected = mu_d * p * (1 - 2 * k / n)
    for row in res.interface_force[0]:
        np.testing.assert_allclose(row, q_expected, rtol=1e-12, atol=1e-12 * mu_d * p)
        assert np.all(np.abs(row) <= mu_d * p * (1 + 1e-12))
    assert res.work_count[0] == 0


# --- E2: graded profile --------------------------------------------------------------

@pytest.mark.parametrize("n,seed", [(2, 0), (5, 1), (12, 2), (60, 3)])
def test_e2_graded_profile_merge_order_tau_and_T(n, seed):
    """Merges at interfaces N-1, N-2, ..., 1; each tau_m; T of eq. (8), all to 1e-9 relative."""
    d, rho, p, mu_d = 0.05, 2.0, 1.5, 0.25
    v0 = np.sort(np.random.default_rng(seed).uniform(1.0, 3.0, n))
    scene = channel(n, values(v0), width=d, density=rho, pressure=p, mu_d=mu_d, mu_s=0.4,
                    t_end=1e3)
    sc, res = solve(scene)
    ev = res.events
    assert list(ev["kind"]) == [0] * (n - 1)  # all merges
    assert list(ev["interface"]) == list(range(n - 1, 0, -1))
    # tau_m = m rho d (v0_{N-m+1} - v0_{N-m}) / (2 mu_d P), m = 1..N-1 (1-based layers)
    m = np.arange(1, n)
    tau = m * rho * d * (v0[n - m] - v0[n - m - 1]) / (2 * mu_d * p)
    np.testing.assert_allclose(np.diff(np.concatenate([[0.0], ev["time"]])), tau,
                               rtol=1e-9, atol=1e-12)
    T = rho * d / (2 * mu_d * p) * np.sum(v0 - v0[0])
    assert res.convergence_time[0] == pytest.approx(T, rel=1e-9)
    # the paper's eq. (7) prints the difference with the wrong sign: negative waiting times
    tau_paper = m * rho * d * (v0[n - m - 1] - v0[n - m]) / (2 * mu_d * p)
    assert np.all(tau_paper < 0)


# --- E3: extrema ---------------------------------------------------------------------

def test_e3_extrema_accelerations():
    """Local max: g - 2 mu_d P/(rho d); local min: g + 2 mu_d P/(rho d); others g (1e-9 rel)."""
    n, d, rho, p, mu_d = 30, 0.01, 1.0, 1.0, 0.3
    scene = channel(n, {"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 4}, width=d,
                    density=rho, pressure=p, mu_d=mu_d, t_end=1.0)
    sc, res = solve(scene)
    t1 = 0.5 * res.events["time"][0]
    scene["run"] = {"t_end": t1, "times": [0.0, t1]}
    sc, res = solve(scene)
    v0 = res.velocity[0, 0]
    accel = (res.velocity[0, 1] - v0) / t1
    padded = np.concatenate([[0.0], v0, [0.0]])  # rough plates: neighbours at rest
    is_max = (v0 > padded[:-2]) & (v0 > padded[2:])
    is_min = (v0 < padded[:-2]) & (v0 < padded[2:])
    rate = 2 * mu_d * p / (rho * d)
    expected = np.where(is_max, G - rate, np.where(is_min, G + rate, G))
    assert is_max.sum() > 3 and is_min.sum() > 3
    np.testing.assert_allclose(accel, expected, rtol=1e-9)
    # the paper's E3 writes g - 2 mu_d P, dropping rho d: a different number here
    assert abs((G - 2 * mu_d * p) - (G - rate)) > 1.0


# --- E4: plug at a quadratic maximum -------------------------------------------------

def _parabola_run(n, curvature, times, mu_d=0.3, p=1.0, rho=1.0, curvature_b=None):
    d = 1.0 / n
    prof = {"kind": "parabola", "mean": 10.0, "curvature": curvature, "center": 0.5}
    if curvature_b is not None:
        prof["curvature_b"] = curvature_b
    scene = channel(n, prof, width=d, density=rho, pressure=p, mu_d=mu_d, mu_s=0.5,
                    run={"t_end": float(times[-1]), "times": [float(t) for t in times]})
    sc, res = solve(scene, events=False)
    return sc, res


def test_e4_width_one_third_law_and_prefactor():
    """w(t) = (12 lambda t / C)^(1/3) within 2% at N = 4000; exponent 1/3 within 2%;
    the paper's eq. (15) prefactor is 18^(1/3) too small."""
    n, C, mu_d, p, rho = 4000, 1.0, 0.3, 1.0, 1.0
    lam = mu_d * p / rho
    times = np.geomspace(1e-5, 4e-3, 9)
    sc, res = _parabola_run(n, C, times, mu_d, p, rho)
    w = res.observables["max_plug_width"][0] * sc.width
    w_exact = (12 * lam * times / C) ** (1 / 3)
    np.testing.assert_allclose(w, w_exact, rtol=0.02)
    slope = np.polyfit(np.log(times), np.log(w), 1)[0]
    assert slope == pytest.approx(1 / 3, rel=0.02)
    w_paper = (2 * lam * times / (3 * C)) ** (1 / 3)
    np.testing.assert_allclose(w / w_paper, 18 ** (1 / 3), rtol=0.02)
    assert np.all(np.abs(w_paper / w - 1) > 0.5)
    # plug velocity V = u0 + g t - (C/4) (12 lambda t / C)^(2/3), within 2% of its deficit
    v_plug = res.velocity[0, :, n // 2]
    deficit = 10.0 + G * times - v_plug
    np.testing.assert_allclose(deficit, C / 4 * (12 * lam * times / C) ** (2 / 3), rtol=0.04)


def test_e4_asymmetric_curvatures():
    """w^3 = 3 lambda (C_l^-1/2 + C_r^-1/2)^2 t within 2% at N = 4000."""
    n, cl, cr = 4000, 1.0, 4.0
    lam = 0.3
    times = np.geomspace(2e-5, 4e-3, 6)
    sc, res = _parabola_run(n, cl, times, curvature_b=cr)
    w = res.observables["max_plug_width"][0] * sc.width
    w_exact = (3 * lam * (cl ** -0.5 + cr ** -0.5) ** 2 * times) ** (1 / 3)
    np.testing.assert_allclose(w, w_exact, rtol=0.02)


def test_e4_power_law_maximum():
    """Maximum u0 - C|x|^p: half-width ((p+1) lambda t / (p C))^(1/(p+1)) within 2%."""
    n, C, power, lam = 4000, 1.0, 4.0, 0.3
    d = 1.0 / n
    times = np.geomspace(1e-4, 2e-2, 6)
    prof = {"kind": "parabola", "mean": 10.0, "curvature": C, "center": 0.5, "power": power}
    scene = channel(n, prof, width=d, pressure=1.0, mu_d=lam, mu_s=0.5,
                    run={"t_end": float(times[-1]), "times": [float(t) for t in times]})
    sc, res = solve(scene, events=False)
    half = 0.5 * res.observables["max_plug_width"][0] * d
    exact = ((power + 1) * lam * times / (power * C)) ** (1 / (power + 1))
    np.testing.assert_allclose(half, exact, rtol=0.02)


# --- E5: extinction of a bump --------------------------------------------------------

def test_e5_bump_extinction_time():
    """T = rho * integral(v0 - v_bg) dx / (2 mu_d P): exact here (1e-9 relative), because the
    background plugs move at g throughout."""
    n, d, rho, p, mu_d = 2000, 1e-3, 1.5, 2.0, 0.2
    v0 = np.full(n, 3.0)
    rng = np.random.default_rng(7)
    v0[900:960] += rng.uniform(0.1, 1.0, 60)
    scene = channel(n, values(v0), width=d, density=rho, pressure=p, mu_d=mu_d, mu_s=0.3,
                    t_end=100.0)
    sc, res = solve(scene, events=False, velocity=False)
    T = rho * np.sum(v0 - 3.0) * d / (2 * mu_d * p)
    assert res.convergence_time[0] == pytest.approx(T, rel=1e-9)


# --- E7: plates ----------------------------------------------------------------------

@pytest.mark.parametrize("load,moves", [(0.9, False), (1.0, False), (1.1, True)])
def test_e7_stack_at_rest_holds_iff_weight_within_twice_static(load, moves):
    """At rest, the stack stays at rest iff N rho g d <= 2 mu_s P (exact boundary included)."""
    n, d, rho, mu_s = 10, 0.01, 1.0, 0.5
    p = n * rho * G * d / (2 * mu_s * load)
    scene = channel(n, values([0.0] * n), width=d, density=rho, pressure=p, mu_d=0.3,
                    mu_s=mu_s, t_end=1.0)
    sc, res = solve(scene)
    v_end = res.velocity[0, -1]
    if moves:
        assert np.all(v_end > 0)
        assert np.all(v_end == v_end[0])
        accel = G - 2 * 0.3 * p / (n * rho * d)
        assert v_end[0] == pytest.approx(accel * 1.0, rel=1e-12)
    else:
        assert np.all(res.velocity[0] == 0.0)


def test_e7_plug_stops_with_zero_gravity():
    """g = 0: a plug at V0 stops at T = N rho d V0 / (2 mu_d P) (1e-12 relative) and stays."""
    n, d, rho, p, mu_d, v0 = 8, 0.01, 2.0, 1.0, 0.3, 1.5
    T = n * rho * d * v0 / (2 * mu_d * p)
    times = [0.0, 0.5 * T, T, 1.5 * T, 3 * T]
    scene = channel(n, values([v0] * n), width=d, density=rho, pressure=p, mu_d=mu_d,
                    mu_s=0.5, gravity=0.0, run={"t_end": 3 * T, "times": times})
    sc, res = solve(scene)
    assert res.velocity[0, 1, 0] == pytest.approx(0.5 * v0, rel=1e-12)
    assert np.all(res.velocity[0, 2:] == 0.0)
    kinds = [dvf.solvers.event.SOLVER.event_kinds[k] for k in res.events["kind"]]
    assert kinds == ["stick", "stick"]
    np.testing.assert_allclose(res.events["time"], T, rtol=1e-12)


# --- E8: incline ---------------------------------------------------------------------

def _incline(n, tilt, mu_s, p, onset, d=0.01, rho=1.0, mu_d=None, t=1e-3):
    scene = {"layers": n, "width": d, "density": rho, "pressure": p, "gravity": G,
             "mu_s": mu_s, "mu_d": mu_s * 0.6 if mu_d is None else mu_d, "tilt": tilt,
             "plate_a": "smooth", "plate_b": "rough", "onset": onset,
             "profile": values([0.0] * n), "run": {"t_end": t, "times": [0.0, t]}}
    return solve(scene, diagnostics=True)


def k_star(tilt, mu_s, p, d=0.01, rho=1.0):
    a = math.radians(tilt)
    return mu_s * p / (rho * G * d * (math.cos(a) - mu_s * math.sin(a)))


@pytest.mark.parametrize("k_target", [2.5, 3.0, 7.0])
def test_e8_shallowest_rule_top_n_layers_go_first(k_target):
    """Shallowest rule: the top n = floor(k*) + 1 layers slide first (integer k* holds)."""
    tilt, mu_s, d, rho = 20.0, 0.4, 0.01, 1.0
    a = math.radians(tilt)
    p = k_target * rho * G * d * (math.cos(a) - mu_s * math.sin(a)) / mu_s
    assert k_star(tilt, mu_s, p) == pytest.approx(k_target, rel=1e-12)
    n_expected = math.floor(k_target + 1e-9) + 1
    mu_d = 0.2 * mu_s

    def rest_holds(n):  # docs/model.md E8: the stack below the top n layers stays at rest
        pk = p + np.arange(n + 1) * rho * d * G * math.sin(a)
        return all((k - n_expected) * rho * d * G * math.cos(a) + mu_d * pk[n_expected]
                   <= mu_s * pk[k] for k in range(n_expected + 1, n + 1))

    n = max(k for k in range(n_expected + 1, n_expected + 6) if rest_holds(k))
    sc, res = _incline(n, tilt, mu_s, p, "shallowest", mu_d=mu_d)
    v = res.velocity[0, 1]
    assert np.all(v[:n_expected] > 0) and np.all(v[:n_expected] == v[0])
    assert np.all(v[n_expected:] == 0.0)
    assert res.ambiguous_onsets[0] >= 1
    assert res.events["interface"][0] == n_expected
    assert res.diagnostics["worst_static_ratio"].max() <= 1 + 1e-9
    # a stack too deep for that condition breaks further down as well
    deep = next(k for k in range(n + 1, 200) if not rest_holds(k))
    sc, res = _incline(deep, tilt, mu_s, p, "shallowest", mu_d=mu_d)
    assert np.any(res.velocity[0, 1, n_expected:] > 0)
    assert res.diagnostics["worst_static_ratio"].max() <= 1 + 1e-9


def test_e8_ratio_rule_whole_stack_slides_as_one_plug():
    """Ratio rule with N > k*: the whole stack slides on plate B as one rigid plug."""
    tilt, mu_s, p = 20.0, 0.4, 0.05
    n = 12
    assert n > k_star(tilt, mu_s, p)
    sc, res = _incline(n, tilt, mu_s, p, "ratio")
    v = res.velocity[0, 1]
    assert np.all(v > 0) and np.all(v == v[0])
    kinds = [dvf.solvers.event.SOLVER.event_kinds[k] for k in res.events["kind"]]
    assert kinds == ["release"]
    assert res.ambiguous_onsets[0] == 1
    assert res.diagnostics["worst_static_ratio"].max() <= 1 + 1e-9


def test_e8_stack_below_critical_stays_at_rest():
    """N <= k*: nothing is overloaded and the stack stays at rest."""
    tilt, mu_s, p = 20.0, 0.4, 1.0
    n = int(k_star(tilt, mu_s, p))
    for onset in ("ratio", "shallowest"):
        sc, res = _incline(n, tilt, mu_s, p, onset)
        assert np.all(res.velocity[0] == 0.0)
        assert res.work_count[0] == 0


@pytest.mark.parametrize("tilt,mu_s", [(30.0, 0.4), (60.0, 0.4), (80.0, 0.4), (60.0, 2.0)])
@pytest.mark.parametrize("onset", ["ratio", "shallowest"])
def test_e8_zero_pressure_edge_case(tilt, mu_s, onset):
    """P = 0: every interface is critical at the same angle (cot(tilt) = mu_s); it slides iff
    cot(tilt) > mu_s, and runs without NaN either way."""
    moves = 1 / math.tan(math.radians(tilt)) > mu_s
    sc, res = _incline(10, tilt, mu_s, 0.0, onset)
    assert np.all(np.isfinite(res.velocity))
    if moves:
        # the top layer goes; how deep the sliding reaches depends on the rule (here the
        # shallowest rule leaves the bottom layer held by plate B: mu_d P_9 + m g cos < mu_s P_10)
        assert res.velocity[0, 1, 0] > 0
        assert res.ambiguous_onsets[0] >= 1
    else:
        assert np.all(res.velocity[0] == 0.0)
    assert res.diagnostics["worst_static_ratio"].max() <= 1 + 1e-9


# --- E6: no plates, mu_s = mu_d: total-variation denoising ----------------------------

def tv_prox(v0, m, w):
    """argmin_u 1/2 sum m_i (u_i - v0_i)^2 + sum_j w_j |u_{j+1} - u_j|, exactly (small N).

    Dual: u = v0 - M^-1 D^T z with z = argmin ||M^-1/2 D^T z - M^1/2 v0|| over |z_j| <= w_j,
    a bounded least-squares problem solved by scipy's active-set BVLS.
    """
    from scipy.optimize import lsq_linear

    n = v0.size
    if not np.any(w > 0):
        return v0.copy()
    D = np.diff(np.eye(n), axis=0)  # (n-1, n): (D u)_j = u_{j+1} - u_j
    A = (D / np.sqrt(m)).T
    z = lsq_linear(A, np.sqrt(m) * v0, bounds=(-w, w), method="bvls", tol=1e-15).x
    return v0 - (D.T @ z) / m


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("masses", ["uniform", "random"])
def test_e6_smooth_plates_equal_coefficients_is_tv_denoising(seed, masses):
    """v(t) - g t equals the TV prox of v0 with weight t mu_d P (1e-9 relative).

    Uniform mu_d P as in docs/model.md E6 (with per-interface coefficients a plug can split
    at a weak interface, and the flow is no longer the prox).
    """
    rng = np.random.default_rng(seed)
    n = 9
    v0 = rng.normal(0.0, 1.0, n)
    density = rng.uniform(0.5, 2.0, n) if masses == "random" else np.full(n, 1.3)
    mu = np.full(n + 1, 0.35)
    mu[0] = mu[n] = 0.0
    d, p, g = 0.1, 0.7, 3.0
    times = [0.0, 0.02, 0.05, 0.1, 0.2, 0.4]
    scene = {"layers": n, "width": d, "density": list(density), "pressure": p, "gravity": g,
             "mu_d": list(mu), "mu_s": list(mu), "plate_a": "smooth", "plate_b": "smooth",
             "profile": values(v0), "run": {"t_end": times[-1], "times": times}}
    sc, res = solve(scene)
    for k, t in enumerate(times):
        u = tv_prox(v0, density * d, t * mu[1:n] * p)
        got = res.velocity[0, k] - g * t
        np.testing.assert_allclose(got, u, rtol=1e-9, atol=1e-9 * np.abs(v0).max())
    assert res.observables["cluster_count"][0, -1] < n  # plugs formed, so the test is not trivial
