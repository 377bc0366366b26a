"""Properties of the exact solver over random scenes (hypothesis).

Random layer counts, masses, tilts, plates, onset rules, per-interface
frictions and initial profiles (with exact ties and layers at rest, so plugs,
sticking and splits all occur).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import dvf
from dvf.observables import SCHEMA, cluster_stats
from dvf.solvers import event
from helpers import channel

SETTINGS = settings(max_examples=80, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def scene_tables(draw, max_layers=12):
    n = draw(st.integers(1, max_layers))
    plate_a = draw(st.sampled_from(["rough", "smooth"]))
    plate_b = draw(st.sampled_from(["rough", "smooth"]))
    mu_s = draw(st.lists(st.floats(0.05, 1.5), min_size=n + 1, max_size=n + 1))
    frac = draw(st.lists(st.floats(0.0, 1.0), min_size=n + 1, max_size=n + 1))
    mu_d = [s * f for s, f in zip(mu_s, frac)]
    if plate_a == "smooth":
        mu_s[0] = mu_d[0] = 0.0
    if plate_b == "smooth":
        mu_s[n] = mu_d[n] = 0.0
    levels = draw(st.lists(st.sampled_from([-2.0, -1.0, 0.0, 0.5, 1.0, 3.0]), min_size=n,
                           max_size=n))
    # jitter of 0 (exact ties) or at least 1e-6: velocities 1e-30 apart are different
    # clusters to the solver but equal to the last bit once g*t is added
    jitter = draw(st.lists(st.floats(-0.3, 0.3).filter(lambda x: x == 0 or abs(x) > 1e-6),
                           min_size=n, max_size=n))
    keep = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    v0 = [lv + (j if k else 0.0) for lv, j, k in zip(levels, jitter, keep)]
    density = draw(st.lists(st.floats(0.5, 3.0), min_size=n, max_size=n))
    scene = {
        "layers": n, "width": draw(st.floats(0.005, 0.05)), "density": density,
        # zero, or forces comparable to gravity: a pressure of 1e-150 gives accelerations that
        # round to equal, so parts that slide apart keep equal velocities to the last bit
        "pressure": draw(st.one_of(st.just(0.0), st.floats(1e-3, 3.0))),
        "gravity": draw(st.one_of(st.just(0.0), st.floats(0.1, 15.0))),
        "tilt": draw(st.sampled_from([0.0, 10.0, 30.0, 60.0])),
        "mu_s": mu_s, "mu_d": mu_d, "plate_a": plate_a, "plate_b": plate_b,
        "onset": draw(st.sampled_from(["ratio", "shallowest"])),
        "profile": {"kind": "values", "values": v0},
        "run": {"t_end": 2.0, "samples": 9, "max_events": 200_000},
    }
    return scene


def scenes():
    return scene_tables().map(dvf.Scene.from_dict)


def _merge_only(scene):
    """The same scene made merge-only: ratio rule, uniform pressure, every boundary force
    (mu_d P, a rough plate's mu_s P) within the weakest internal mu_s P."""
    scene = dict(scene, onset="ratio", tilt=0.0, pressure=scene["pressure"] or 1.0)
    n = scene["layers"]
    mu_s = list(scene["mu_s"])
    cap = min(mu_s[1:n]) if n > 1 else 0.0
    scene["mu_d"] = [min(x, cap) for x in scene["mu_d"]]
    for j in (0, n):
        mu_s[j] = min(mu_s[j], cap)
    scene["mu_s"] = mu_s
    return dvf.Scene.from_dict(scene)


def _run(sc, **kw):
    v0 = sc.initial_velocities(1)
    return event.solve(sc, v0, **{"events": True, **kw})


@SETTINGS
@given(scenes())
def test_momentum_static_bounds_and_finiteness(sc):
    """Between event times momentum changes by exactly the external force times the interval
    (to 1e-12 of the momentum scale: total mass times the largest speed reachable);
    every cluster's internal and plate-holding forces stay within mu_s P; no NaN."""
    res = _run(sc, diagnostics=True, forces=True)
    dg = res.diagnostics
    assert np.all(np.isfinite(res.velocity))
    assert np.all(np.isfinite(res.interface_force))
    assert np.all(dg["worst_static_ratio"] <= 1 + 1e-9)
    t, p, f = dg["time"], dg["momentum"], dg["external_force"]
    dt = np.diff(t)
    assert np.all(dt >= 0)  # events at t = 0 after the initial consolidation give dt = 0
    scale = np.sum(sc.mass) * (np.abs(sc.initial_velocities(1)).max() + sc.gravity * 2.0 + 1.0)
    np.testing.assert_allclose(np.diff(p), f[:-1] * dt, rtol=0, atol=1e-12 * scale)
    # at the output times too, no interface carries more than mu_s P
    bound = sc.mu_s * sc.pressure
    assert np.all(np.abs(res.interface_force[0]) <= bound * (1 + 1e-9) + 1e-12 * scale)


def _assert_observables_from_velocities(res, sc):
    """Every observable of the schema the kernel recorded equals the one recomputed from
    the velocities (dvf.observables), after t = 0, for the first member."""
    ref = cluster_stats(res.velocity[0, 1:], sc.plate_a, sc.plate_b)
    for obs in SCHEMA:
        np.testing.assert_array_equal(res.observables[obs.name][0, 1:], ref[obs.name],
                                      err_msg=obs.name)


@SETTINGS
@given(scenes())
def test_kernel_observables_equal_reference(sc):
    """The in-kernel counts equal those recomputed from the velocities (dvf.observables).

    Not at t = 0: a cluster that splits at t = 0 has parts of equal velocity, which the
    velocities alone cannot tell apart. Likewise an interface of zero strength
    (mu_s P = 0) may part two layers that go on moving identically, so such scenes are
    left out here (their dynamics is checked by the other properties), and so are runs
    with ambiguous onsets: an exact tie of ratios (P = 0 on an incline) can part layers
    that then move identically, and which parts is the onset rule's choice.
    """
    assume(np.all(sc.mu_s[1:-1] * sc.pressure[1:-1] > 0))
    res = _run(sc)
    assume(res.ambiguous_onsets[0] == 0 or np.all(res.observables["cluster_count"][0] == 1))
    _assert_observables_from_velocities(res, sc)


@SETTINGS
@given(scene_tables().filter(lambda d: d["layers"] > 1).map(_merge_only))
def test_split_path_equals_merge_only_path(sc):
    """Where a scene cannot split, the full checks and the merge-only path agree: the same
    events, times and velocities to 1e-12 relative (the full path joins meetings that fall
    within 1e-12 of one instant together, the fast path one after the other)."""
    assert not event.can_split(sc)
    full = _run(sc, split_checks=True)
    fast = _run(sc, split_checks=False)
    _assert_same_run(full, fast)


def _assert_same_run(full, fast):
    scale = np.abs(full.velocity).max() + 1.0
    np.testing.assert_allclose(full.velocity, fast.velocity, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_array_equal(full.observables["cluster_count"], fast.observables["cluster_count"])
    order_f = np.lexsort((full.events["interface"], full.events["time"]))
    order_m = np.lexsort((fast.events["interface"], fast.events["time"]))
    for key in ("kind", "interface"):
        np.testing.assert_array_equal(np.sort(full.events[key]), np.sort(fast.events[key]))
    np.testing.assert_allclose(full.events["time"][order_f], fast.events["time"][order_m],
                               rtol=1e-12, atol=1e-15)


def test_split_path_equals_merge_only_path_on_a_large_channel():
    """The same on a 3000-layer white-noise channel (thousands of merges)."""
    sc = dvf.Scene.from_dict({
        "layers": 3000, "width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_d": 0.3,
        "mu_s": 0.5, "profile": {"kind": "white", "mean": 0.5, "amplitude": 1.0, "seed": 3},
        "run": {"t_end": 5.0, "samples": 21, "spacing": "log"}})
    assert not event.can_split(sc)
    v0 = sc.initial_velocities(2)
    full = event.solve(sc, v0, split_checks=True, events=True)
    fast = event.solve(sc, v0, split_checks=False, events=True)
    assert fast.work_count.sum() > 3000
    _assert_same_run(full, fast)


def test_an_output_after_one_at_a_split_is_recorded_not_copied():
    """A split at t = 0 leaves two plugs of equal velocity, which then part with no
    event: the output after one at that instant must be recorded afresh (found by
    hypothesis; the copy of the previous output's observables had 0 extremal plugs)."""
    sc = dvf.Scene.from_dict({
        "layers": 6, "width": 0.03125, "density": 1.0, "pressure": 1.0, "gravity": 0.0,
        "mu_s": [1.0, 1.0, 1.0, 0.125, 1.0, 0.25, 1.0],
        "mu_d": [0.0, 0.0, 0.0, 0.0, 0.0, 0.25, 0.0], "onset": "ratio",
        "profile": {"kind": "values", "values": [-2.0, -2.0, -2.0, -2.0, -2.0, 0.0]},
        "run": {"t_end": 2.0, "samples": 9}})
    res = _run(sc)
    assert list(res.events["time"]) == [0.0, 0.5]  # the split, then a merge at 0.5
    _assert_observables_from_velocities(res, sc)


@pytest.mark.parametrize("splits", [False, True])
def test_kernel_observables_equal_reference_across_bitmap_words(splits):
    """The kernel finds its plugs through a bitmap of 64-layer words: plugs that start
    at layers 0, 63, 127 and 256 (first and last bits of words, the sign bit among
    them), across word edges and over several words, in 300 layers, merge-only and
    (on an incline, with frictions that differ per interface) splitting and crossing,
    all give the observables recomputed from the velocities at every output time."""
    rng = np.random.default_rng(5)
    v = rng.normal(2.0, 1.0, 300)
    for a, b in ((0, 2), (63, 64), (65, 67), (127, 200), (256, 299)):
        v[a:b + 1] = v[a]
    mu_s = rng.uniform(0.05, 1.5, 301) if splits else np.full(301, 0.5)
    mu_d = 0.8 * mu_s if splits else np.full(301, 0.3)
    sc = dvf.Scene.from_dict({
        "layers": 300, "width": 1e-2, "density": 1.0, "pressure": 1.0,
        "mu_d": mu_d.tolist(), "mu_s": mu_s.tolist(), "gravity": 9.81,
        "tilt": 30.0 if splits else 0.0, "profile": {"kind": "values", "values": v.tolist()},
        "run": {"t_end": 2.0, "samples": 61, "spacing": "log", "t_first": 1e-9}})
    assert event.can_split(sc) == splits
    res = event.solve(sc, sc.initial_velocities(1), events=True)
    names = list(res.event_kinds)
    kinds = np.bincount(res.events["kind"], minlength=len(names))
    plugs = res.observables["plug_count"][0]
    if splits:
        assert kinds[names.index("split")] > 10 and plugs.max() > 20
    else:
        assert kinds.sum() == kinds[0] and plugs[0] == 5 and plugs.max() > 20
    _assert_observables_from_velocities(res, sc)


@pytest.mark.parametrize("geometry", ["channel", "pipe"])
def test_a_plugs_section_share_is_the_cumulative_shares_difference_bit_for_bit(geometry):
    """The kernel computes a plug's share of the section (it keeps no array of them): the
    same float as the difference of dvf.observables.section_cumulative, which the
    reference observables use, for plugs anywhere in stacks of 2 to 2^20 + 1 layers."""
    from dvf.observables import section_cumulative, section_share

    rng = np.random.default_rng(3)
    for n in (2, 3, 7, 1000, 2**20 + 1):
        cum = section_cumulative(n, geometry)
        a = rng.integers(0, n - 1, 300)
        b = np.minimum(a + rng.integers(1, n, 300), n - 1)
        got = np.array([section_share(int(i), int(k), n, geometry == "pipe")
                        for i, k in zip(a, b)])
        np.testing.assert_array_equal(got, cum[b + 1] - cum[a], err_msg=str(n))


@pytest.mark.parametrize("layered", [False, True])
def test_a_uniform_capacity_passed_as_one_value_changes_nothing(monkeypatch, layered):
    """mu_d P and mu_s P reach the kernel as one value where they are the same at every
    interface (8 bytes a layer less each): a run with the split checks, its forces and its
    diagnostics are bit-identical to one given the full arrays. Uniform: a vertical
    channel that sticks to and is released by its plates; layered: an incline (P grows
    with depth) with mu_s per interface, kept whole."""
    rng = np.random.default_rng(8)
    sc = dvf.Scene.from_dict({
        "layers": 200, "width": 1e-2, "density": 1.0, "pressure": 1.0,
        "mu_s": rng.uniform(0.3, 0.6, 201).tolist() if layered else 0.3, "mu_d": 0.25,
        "gravity": 9.81 if layered else 1.0, "tilt": 30.0 if layered else 0.0,
        "onset": "shallowest",
        "profile": {"kind": "white", "mean": 1.0 if layered else 0.0,
                    "amplitude": 1.0 if layered else 0.3, "seed": 4},
        "run": {"t_end": 1.0, "samples": 21}})
    assert event.can_split(sc)
    for c in (sc.dynamic_capacity, sc.static_capacity):
        assert event.capacity(c).size == (sc.layers + 1 if layered else 1)
    kw = dict(forces=True, diagnostics=True)
    compact = event.solve(sc, sc.initial_velocities(2), **{"events": True, **kw})
    monkeypatch.setattr(event, "capacity", lambda c: c)
    full = event.solve(sc, sc.initial_velocities(2), **{"events": True, **kw})
    assert compact.work_count.sum() > 200
    kinds = set(compact.events["kind"].tolist())
    names = compact.event_kinds
    assert {names.index("stick"), names.index("release")} <= kinds or layered
    for name in ("velocity", "interface_force"):
        np.testing.assert_array_equal(getattr(compact, name), getattr(full, name), err_msg=name)
    for name, arr in full.observables.items():
        np.testing.assert_array_equal(compact.observables[name], arr, err_msg=name)
    for key, arr in full.diagnostics.items():
        np.testing.assert_array_equal(compact.diagnostics[key], arr, err_msg=key)
    for key, arr in full.events.items():
        np.testing.assert_array_equal(compact.events[key], arr, err_msg=key)


@pytest.mark.parametrize("case", ["splits", "white", "ties"])
def test_both_queue_kinds_give_bit_identical_runs(monkeypatch, case):
    """The event queue keeps its buckets in lists below HEAP_BLOCKS_FROM layers and in
    blocks from there, the blocks' next entries in their front; both pop the same
    sequence, so a run is bit-identical either way: velocities, observables, the event
    log and the diagnostics. ``ties``: a symmetric parabola, whose two halves meet at
    the same instants, so the front orders ties by interface."""
    from dvf.solvers.event import _layout

    rng = np.random.default_rng(7)
    if case == "splits":
        mu_s = rng.uniform(0.05, 1.5, 301)
        sc = dvf.Scene.from_dict({
            "layers": 300, "width": 1e-2, "density": 1.0, "pressure": 1.0,
            "mu_d": (0.8 * mu_s).tolist(), "mu_s": mu_s.tolist(), "gravity": 9.81,
            "tilt": 30.0, "profile": {"kind": "white", "mean": 2.0, "amplitude": 1.0},
            "run": {"t_end": 2.0, "samples": 31, "spacing": "log", "t_first": 1e-6}})
    elif case == "white":
        sc = dvf.Scene.from_dict({
            "layers": 3000, "width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_d": 0.3,
            "mu_s": 0.5, "profile": {"kind": "white", "mean": 0.5, "amplitude": 1.0},
            "run": {"t_end": 5.0, "samples": 21, "spacing": "log"}})
    else:
        sc = dvf.Scene.from_dict({
            "layers": 2000, "width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_d": 0.3,
            "mu_s": 0.5, "plate_a": "smooth", "plate_b": "smooth",
            "profile": {"kind": "parabola", "mean": 1.0, "curvature": 1.0},
            "run": {"t_end": 50.0, "samples": 21, "spacing": "log"}})
    v0 = sc.initial_velocities(2)
    kinds = []
    work = event._work

    def recorded(n):  # the queue kind each run gets
        F, I, ctr = work(n)
        kinds.append(int(ctr[_layout.C_HKIND]))
        return F, I, ctr

    monkeypatch.setattr(event, "_work", recorded)
    runs = []
    for start in (10**9, 0):  # lists, then blocks
        monkeypatch.setattr(_layout, "HEAP_BLOCKS_FROM", start)
        runs.append(event.solve(sc, v0, diagnostics=True, events=True))
    assert kinds == [0, 1]
    lists, blocks = runs
    assert lists.work_count.sum() > 300
    if case == "ties":  # events at the same instant, many
        t = lists.events["time"]
        assert np.sum(t[1:] == t[:-1]) > 100
    np.testing.assert_array_equal(lists.velocity, blocks.velocity)
    for name in lists.observables:
        np.testing.assert_array_equal(lists.observables[name], blocks.observables[name])
    for key in lists.events:
        np.testing.assert_array_equal(lists.events[key], blocks.events[key])
    for key in lists.diagnostics:
        np.testing.assert_array_equal(lists.diagnostics[key], blocks.diagnostics[key])


def test_same_seed_bit_identical_and_batching_independent():
    """Same seed, same bits; a member's result does not depend on the batch it ran in."""
    sc = dvf.Scene.from_dict({
        "layers": 300, "width": 1e-2, "density": 1.0, "pressure": 1.0, "mu_d": 0.2,
        "mu_s": 0.6, "tilt": 10.0,
        "profile": {"kind": "fbm", "hurst": 0.3, "amplitude": 2.0, "seed": 11},
        "run": {"t_end": 3.0, "samples": 15}})
    a = event.solve(sc, sc.initial_velocities(4), events=True)
    b = event.solve(sc, sc.initial_velocities(4), events=True)
    np.testing.assert_array_equal(a.velocity, b.velocity)
    np.testing.assert_array_equal(a.events["time"], b.events["time"])
    one = event.solve(sc, sc.initial_velocities(1, first=2), events=True)
    np.testing.assert_array_equal(one.velocity[0], a.velocity[2])
    np.testing.assert_array_equal(one.convergence_time[0], a.convergence_time[2])
    d1 = dvf.simulate(sc, member=2, history="x")
    d2 = dvf.simulate(sc, member=2, history="x")
    assert d1.identical(d2)
    np.testing.assert_array_equal(d1.velocity.values, a.velocity[2])


@pytest.mark.parametrize("kind", ["graded", "white", "random_walk", "fbm", "smooth"])
def test_every_profile_kind_runs_clean(kind):
    extra = {"hurst": 0.7} if kind == "fbm" else {"correlation": 0.05} if kind == "smooth" else {}
    sc = dvf.Scene.from_dict({
        "layers": 200, "width": 1e-2, "density": 1.0, "pressure": 1.0, "mu_d": 0.3,
        "mu_s": 0.5, "profile": {"kind": kind, **extra}, "run": {"t_end": 1.0}})
    res = event.solve(sc, sc.initial_velocities(3), diagnostics=True, events=True)
    assert np.all(np.isfinite(res.velocity))
    assert res.diagnostics["worst_static_ratio"].max() <= 1 + 1e-9


def test_merge_only_path_refused_where_splits_can_happen():
    sc = dvf.Scene.from_dict({
        "layers": 5, "width": 0.1, "density": 1.0, "pressure": 1.0, "mu_d": 0.05,
        "mu_s": [0.5, 0.1, 0.5, 0.5, 0.5, 0.5], "profile": {"kind": "white"},
        "run": {"t_end": 1.0}})
    assert event.can_split(sc)
    with pytest.raises(ValueError, match="split_checks"):
        event.solve(sc, sc.initial_velocities(1), split_checks=False)


def _at_event_times(sc, table):
    """The scene re-run with its output times at every event time (and 0 and t_end), so
    that between two output times every layer's velocity is linear in time."""
    first = _run(sc, events=True, velocity=False)
    times = np.unique(np.r_[0.0, first.events["time"], sc.t_end])
    run = {"times": times.tolist(), "t_end": sc.t_end, "max_events": 200_000}
    return dvf.Scene.from_dict(dict(table, run=run))


@SETTINGS
@given(scene_tables())
def test_energy_balance_closes_and_no_interface_gains_energy(table):
    """Between event times accelerations are constant, so with the output times at every
    event the work integrals are exact: the change of kinetic energy equals the work of
    gravity minus the friction dissipation (interfaces and plates) to 1e-12 of the energy
    turned over, and at every event time each sliding interface's friction force opposes
    its relative velocity (dissipation >= 0)."""
    sc = dvf.Scene.from_dict(table)
    fine = _at_event_times(sc, table)
    assume(fine.times.size >= 4)  # at least two events: something to balance
    res = _run(fine, events=False, forces=True)
    v, q, t = res.velocity[0], res.interface_force[0], res.times
    m = fine.mass
    zero = np.zeros((t.size, 1))
    rel = np.diff(np.hstack([zero if fine.plate_a == "rough" else v[:, :1], v,
                             zero if fine.plate_b == "rough" else v[:, -1:]]), axis=1)
    cd = fine.mu_d * fine.pressure
    dt = np.diff(t)
    ke = 0.5 * (m * v ** 2).sum(axis=1)
    gravity_work = (m * fine.gz * 0.5 * (v[1:] + v[:-1]) * dt[:, None]).sum()
    # |relative velocity| is linear between events (a sign change would be an event)
    dissipation = (cd * np.abs(0.5 * (rel[1:] + rel[:-1])) * dt[:, None]).sum()
    turnover = abs(ke).max() + abs(gravity_work) + dissipation + 1e-300
    assert abs(ke[-1] - ke[0] - gravity_work + dissipation) <= 1e-12 * turnover
    if dissipation > 1e-3 * turnover:  # the balance above would fail without it
        assert abs(ke[-1] - ke[0] - gravity_work) > 1e-6 * turnover
    sliding = np.abs(rel) > 1e-9 * (np.abs(v).max() + 1e-300)
    power_scale = (np.abs(q).max() + cd.max()) * np.abs(rel).max() + 1e-300
    # (a force that should be 0 comes out of the force line as 1e-17)
    assert np.all(q[sliding] * rel[sliding] >= -1e-12 * power_scale)


@SETTINGS
@given(scene_tables(), st.integers(2, 5))
def test_results_do_not_depend_on_the_order_members_run_in(table, members):
    table = dict(table, profile={"kind": "random_walk", "mean": 0.5, "amplitude": 0.5,
                                 "seed": 3})
    sc = dvf.Scene.from_dict(table)
    v0 = sc.initial_velocities(members)
    ahead = event.solve(sc, v0, events=False)
    behind = event.solve(sc, v0[::-1], events=False)
    np.testing.assert_array_equal(ahead.velocity, behind.velocity[::-1])
    np.testing.assert_array_equal(ahead.convergence_time, behind.convergence_time[::-1])


def test_wall_time_is_each_members_own():
    """Members that one kernel call runs together share its time by their events: a
    member with no event (one plug) gets far less than one with N - 1 merges."""
    n = 3000
    sc = dvf.Scene.from_dict(channel(n, {"kind": "white", "mean": 3.0, "seed": 1},
                                     run={"t_end": 100.0, "samples": 3}))
    v0 = sc.initial_velocities(3)
    v0[1] = 2.0  # one plug: no event at all
    res = event.solve(sc, v0, velocity=False)
    assert res.work_count[1] == 0 and res.work_count[0] == n - 1
    assert res.wall_time[1] < 0.5 * min(res.wall_time[0], res.wall_time[2]), res.wall_time
    assert np.all(res.wall_time > 0)


def test_member_share_keeps_moving_past_the_expected_events():
    """Where clusters can split, a member may take many times the events expected of it:
    its share of the bar keeps rising, continuous and below its cap, instead of resting
    there; on a merge-only scene the share stays events over N - 1."""
    from dvf.solvers.event import SETUP_EVENTS_PER_LAYER, _member_share

    n, none = 1001, np.zeros(0)
    setup = SETUP_EVENTS_PER_LAYER * n
    xs = np.linspace(0, 20 * n, 2001)
    split = np.array([_member_share(x, none, n, True, 0.0) for x in xs])
    assert np.all(np.diff(split) > 0) and split[-1] < 0.99
    assert split[np.searchsorted(xs, 5 * n)] > 0.9  # still moving at 5x the guess
    assert np.abs(np.diff(split)).max() < 2 * (xs[1] - xs[0]) / (n - 1 + setup)  # no jump
    merge = [_member_share(x, none, n, False, 0.0) for x in (0.0, 400.0, 999.0)]
    assert merge == pytest.approx([min((x + setup) / (n - 1 + setup), 0.99)
                                   for x in (0.0, 400.0, 999.0)])
    assert _member_share(10.0, none, n, True, 0.7) == 0.7  # never below the time share
    finished = np.array([3000.0, 5000.0])  # members done: their mean is the guess
    assert _member_share(8000.0 + 1000.0, finished, n, True, 0.0) == pytest.approx(
        (1000.0 + setup) / (4000.0 + setup))
