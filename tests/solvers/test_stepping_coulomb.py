"""The stepping solver with constant friction and mu_s > mu_d: meetings that stick (docs/model.md,
numerical methods), checked against the exact event solver on random scenes."""

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

import dvf
from dvf.solvers import event, stepping

#: first order: at every dt, the error is at most this times dt times the scene's
#: acceleration scale (|g| + 2 max(mu_s P area) / min mass). On three batches of 400
#: scenes of the kind drawn below (scripts/stepping_order.py, seeds 1, 2 and 30; 381
#: neither exact to rounding nor ambiguous) the ratio had median 0.05 and maximum 1.9
#: (at dt = 1e-3, where that scene's A dt is 9% of its speed and a stick comes a step
#: late); twice that leaves room for the scenes hypothesis draws. An error that does
#: not shrink with dt (a meeting that fails to stick) is far beyond it at 1e-4.
ORDER_CONSTANT = 4.0


def laboratory_scene(rng):
    """A small channel or pipe in laboratory units drawn from ``rng``: per-interface
    coefficients, P 10-300 Pa, g 0-30 m/s2, plate A rough or smooth (smooth in a pipe), a
    third of the channels tilted, speeds -1 to 4 m/s, 0.2 s."""
    n = int(rng.integers(1, 13))
    pipe = rng.random() < 0.4
    plate_a = "smooth" if pipe or rng.random() < 0.5 else "rough"
    plate_b = "rough" if rng.random() < 0.8 else "smooth"
    mu_s = rng.uniform(0.1, 1.0, n + 1)
    mu_d = mu_s * rng.uniform(0.1, 1.0, n + 1)
    for j, plate in ((0, plate_a), (n, plate_b)):
        if plate == "smooth":
            mu_s[j] = mu_d[j] = 0.0
    scene = {"layers": n, "width": 1e-3, "density": float(rng.uniform(500, 3000)),
             "pressure": float(rng.uniform(10, 300)), "gravity": float(rng.uniform(0, 30)),
             "mu_d": mu_d.tolist(), "mu_s": mu_s.tolist(), "plate_a": plate_a,
             "plate_b": plate_b,
             "profile": {"kind": "values", "values": rng.uniform(-1, 4, n).round(3).tolist()},
             "run": {"t_end": 0.2, "samples": 21}}
    if pipe:
        scene["geometry"] = "pipe"
    elif rng.random() < 0.3:
        scene["tilt"] = float(rng.uniform(0, 60))
    return scene


def stepping_errors(scene, dts):
    """The exact run, its velocity and acceleration scales, and the stepping solver's largest
    velocity error at each ``dt``."""
    sc = dvf.Scene.from_dict(scene)
    v0 = sc.initial_velocities(1)
    exact = event.solve(sc, v0)
    speed = np.abs(exact.velocity).max()
    accel = abs(sc.gravity) + 2.0 * sc.static_capacity.max() / sc.mass.min()
    errors = [np.abs(stepping.solve(sc, v0, dt=dt).velocity - exact.velocity).max()
              for dt in dts]
    return exact, speed, accel, errors


def event_gap(exact):
    """The shortest time between two of the exact run's events (events within 1e-12 s of
    each other count as one instant: a step resolves those together); inf if fewer."""
    t = np.unique(np.round(np.asarray(exact.events["time"]), 12))
    return float(np.diff(t).min()) if t.size > 1 else np.inf


def resolving_dt(gap):
    """The step dt = 1e-4 s, or where two events are closer, the power of ten below their
    gap (at least 1e-6 s)."""
    return min(1e-4, max(1e-6, 10.0 ** np.floor(np.log10(gap)))) if gap > 0 else 1e-6


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**63))
@example(734168806)  # a cross 17 us before a merge (found by hypothesis)
def test_stepping_is_first_order_on_random_laboratory_scenes(seed):
    """At a step dt that resolves the exact run's events (:func:`resolving_dt`: 1e-4 s, or
    below the gap between two closer events) the error is below 1e-2 of the largest speed
    and at most ORDER_CONSTANT * dt * (acceleration scale), and so it is at 10 dt where
    that still resolves them. (Two events closer than a step, a cross 17 us before a
    merge, can leave a lasting error of 3% of the speed at 1e-4 s that falls to 2e-5 at
    1e-5 s: first order sets in once dt resolves the scene. The error at fixed output
    times is first order but not smooth in dt: an event just after a step boundary, or a
    merge a step early that leaves the same plug velocity, makes it change little between
    two dt; so the bound is checked at each dt and the tenfold fall on the batch below.)

    Scenes with ambiguous onsets are left out: where two continuations are consistent
    (docs/model.md, onset rule) the stepping solver may follow the other."""
    scene = laboratory_scene(np.random.default_rng(seed))
    sc = dvf.Scene.from_dict(scene)
    v0 = sc.initial_velocities(1)
    exact = event.solve(sc, v0, events=True)
    if exact.ambiguous_onsets.sum():
        return
    gap = event_gap(exact)
    fine_dt = resolving_dt(gap)
    dts = (10 * fine_dt, fine_dt) if 10 * fine_dt <= gap else (fine_dt,)
    _, speed, accel, errors = stepping_errors(scene, dts)
    assert errors[-1] <= 1e-2 * speed, (errors[-1] / speed, fine_dt, scene)
    for dt, err in zip(dts, errors):
        assert err <= ORDER_CONSTANT * dt * accel, (dt, err / (dt * accel), scene)


def test_stepping_error_falls_tenfold_with_dt_on_a_batch_of_random_scenes():
    """120 seeded random scenes: among those not solved to rounding at both dt (pure merges
    are exact at any dt) and without ambiguous onsets, the median of E(1e-3) / E(1e-4) is
    at least 5 (measured: 9.9, 10.0 and 10.8 on three batches of 400,
    scripts/stepping_order.py), and none has E(1e-4) above 1e-2 of its largest speed
    (measured: at most 3.7e-3)."""
    ratios = []
    rng = np.random.default_rng(30)
    for _ in range(120):
        scene = laboratory_scene(rng)
        exact, speed, accel, (coarse, fine) = stepping_errors(scene, (1e-3, 1e-4))
        if exact.ambiguous_onsets.sum() or max(coarse, fine) < 1e-10 * speed:
            continue
        assert fine <= 1e-2 * speed, (fine / speed, scene)
        ratios.append(coarse / fine)
    assert len(ratios) >= 25, len(ratios)
    assert np.median(ratios) >= 5.0, np.round(np.sort(ratios), 2)


def test_a_meeting_that_needs_more_than_mu_d_p_sticks():
    """Two layers (rho d = 1.5 kg/m2, g = 9.81), plate A rough (mu_d 0.8, mu_s 0.9), plate B
    smooth, interface 1 mu_d 0.2 / mu_s 0.5, P = 100 Pa, v0 = (3, 1) m/s. Layer 1 feels
    -80 - 20 Pa, layer 2 +20 Pa: the gap closes at 120 / 1.5 = 80 m/s2, so they meet at t1
    = 0.025 s, at v1 = 3 - t1 (100 / 1.5 - g). The plug then slows at a = g - 80 / 3, and holding layer 2 to it needs 1.5 (g - a) = 40 Pa:
    above mu_d P = 20 and within mu_s P = 50, so they stick, stop at t1 + v1 / |a| and stay
    (the plate holds 29.4 Pa of weight with up to 90). A merge and a stop each come out
    exactly in one implicit step, so the stepping solver matches at every dt to rounding;
    with only the mu_d bound at the meeting layer 2 slid past and still moved at 0.96 m/s
    at 0.2 s."""
    scene = {"layers": 2, "width": 1e-3, "density": 1500.0, "pressure": 100.0,
             "mu_d": [0.8, 0.2, 0.0], "mu_s": [0.9, 0.5, 0.0], "plate_a": "rough",
             "plate_b": "smooth", "profile": {"kind": "values", "values": [3.0, 1.0]},
             "run": {"times": [0.0, 0.025, 0.05, 0.1, 0.2]}}
    g, m = 9.81, 1.5
    t1 = 2.0 / (120.0 / m)
    v1 = 3.0 - t1 * (100.0 / m - g)
    a = g - 80.0 / (2 * m)
    plug = [v1, v1 + a * (0.05 - t1), v1 + a * (0.1 - t1), 0.0]
    assert t1 + v1 / -a < 0.2
    sc = dvf.Scene.from_dict(scene)
    v0 = sc.initial_velocities(1)
    exact = event.solve(sc, v0).velocity[0]
    np.testing.assert_allclose(exact[1:], np.repeat(plug, 2).reshape(4, 2), rtol=0, atol=1e-12)
    for dt in (1e-3, 1e-4, 1e-5):
        got = stepping.solve(sc, v0, dt=dt).velocity[0]
        np.testing.assert_allclose(got, exact, rtol=0, atol=1e-9, err_msg=f"dt = {dt}")
