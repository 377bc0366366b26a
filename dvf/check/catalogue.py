"""The catalogue of stiff and extreme cases (``docs/model.md``, last section), run by
``dvf check``.

Every case is a scene with the behaviour it must show: an exact result, or an
invariant. Every solver that applies runs it:

* ``event`` (exact): the case's own check, plus the invariants of its
  diagnostics at every event time: momentum changes by exactly the external
  force times the time between events (residual relative to the momentum and
  impulse involved), and every cluster's internal forces stay within
  ``mu_s P`` (worst ratio ``|q| / (mu_s P)``, at most ``1 + 1e-9``); no NaN.
* ``stepping``: its velocities at the output times against the exact ones,
  within ``STEPPING_TOL`` of the largest speed (it is first order; ``dt`` is
  ``t_end / 2000``), and no NaN.
* ``regularized``: only where the case has no static friction to hold
  (``mu_s = mu_d`` everywhere), against the exact velocities within
  ``REGULARIZED_TOL``; elsewhere it is skipped, because it has no static
  coefficient (documented in :mod:`dvf.solvers.regularized`).

``--quick`` runs the cases marked quick (the subset CI runs).
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .. import store
from .._version import __version__
from ..scene import Scene
from ..registry import Registry
from ..solvers import SOLVERS, event

#: the title of dvf check's table (how a rerun knows the file as its own)
TITLE = "dvf check: stiff and extreme cases"

STEPPING_TOL = 2e-2
REGULARIZED_TOL = 5e-2
MOMENTUM_TOL = 1e-9
STATIC_TOL = 1e-9


def _scene(n=20, **kw):
    """A case's scene: a white-noise channel with ``kw`` changed (``None``: left out)."""
    d = {"layers": n, "width": 0.01, "density": 1500.0, "pressure": 100.0, "mu_d": 0.3,
         "mu_s": 0.5, "profile": {"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 3},
         "run": {"t_end": 1.0, "samples": 11}}
    d.update(kw)
    return {k: v for k, v in d.items() if v is not None}


def _values(v):
    return {"kind": "values", "values": [float(x) for x in v]}


@dataclass
class Case:
    name: str
    table: dict
    check: object  # check(scene, result) -> (ok, detail), on the exact result
    quick: bool = True
    what: str = ""
    compare: bool = True  # compare the other solvers with the exact result
    solver: str = "event"  # the solver that makes the reference result and is checked


def _ok(cond, detail):
    return bool(cond), detail


def _plates(scene):
    """The dynamic friction force of both plates on a plug spanning the stack."""
    cd = scene.dynamic_capacity
    return cd[0] + cd[scene.layers]


def _rigid(scene, res):
    """One plug between rough plates: V(t) = V0 + (g - 2 mu_d P / (rho L)) t (E1, E7); in a
    pipe V0 + (g - 2 mu_d P / (rho R)) t (E12a)."""
    v0 = res.initial_velocity[0, 0]
    acc = scene.gz - _plates(scene) / scene.mass.sum()
    t = res.times
    expect = np.where(v0 + acc * t > 0, v0 + acc * t, 0.0) if acc < 0 else v0 + acc * t
    err = np.abs(res.velocity[0] - expect[:, None]).max() / max(abs(v0), 1e-300)
    return _ok(err < 1e-12 and (res.observables["cluster_count"][0] == 1).all(),
               f"rigid plug, max relative error {err:.1e}")


def _at_rest(scene, res):
    return _ok((res.velocity[0] == 0).all(), "stays exactly at rest")


def _moves(scene, res):
    return _ok(np.abs(res.velocity[0, -1]).max() > 0, "starts moving")


def _free_fall(scene, res):
    v0 = res.initial_velocity[0]
    expect = v0[None, :] + scene.gz * res.times[:, None]
    err = np.abs(res.velocity[0] - expect).max() / max(np.abs(expect).max(), 1e-300)
    return _ok(err < 1e-12, f"no friction: free fall, max relative error {err:.1e}")


def _stops(scene, res):
    """g = 0: a plug at V0 stops at T = N rho d V0 / (2 mu_d P) and stays stuck (E7; in a
    pipe T = rho R V0 / (2 mu_d P))."""
    v0 = res.initial_velocity[0, 0]
    T = scene.mass.sum() * v0 / _plates(scene)
    t = res.times
    expect = np.maximum(v0 * (1 - t / T), 0.0)
    err = np.abs(res.velocity[0] - expect[:, None]).max() / v0
    return _ok(err < 1e-12 and (res.velocity[0, -1] == 0).all(),
               f"stops at T = {T:.6g} s and stays, max relative error {err:.1e}")


def _symmetric(scene, res):
    """A mirror-symmetric profile between equal plates stays mirror-symmetric."""
    v = res.velocity[0]
    err = np.abs(v - v[:, ::-1]).max() / max(np.abs(v).max(), 1e-300)
    return _ok(err < 1e-12, f"mirror symmetry kept to {err:.1e}")


def _one_plug_eventually(scene, res):
    return _ok(np.isfinite(res.convergence_time[0]), "ends as one plug")


def _invariants_only(scene, res):
    return True, "invariants"


def catalogue():
    """The cases, in the order of ``docs/model.md`` (stiff and extreme cases)."""
    rng = np.random.default_rng(7)
    gaps = np.cumsum(np.r_[0.0, np.array([1e-15, 1e-9, 1e-3, 1.0, 1e3, 1e6] * 3)])
    sym = np.r_[np.linspace(1, 4, 10), np.linspace(4, 1, 10)]
    crit = math.degrees(math.atan(1 / 0.4))  # cot(a) = mu_s: a deep enough stack slides
    return [
        Case("mu_d = mu_s", _scene(mu_d=0.4, mu_s=0.4, run={"t_end": 50.0, "samples": 11}),
             _one_plug_eventually,
             what="static and dynamic friction equal"),
        Case("mu_d = 1e-12", _scene(mu_d=1e-12, mu_s=0.5, run=_log(1e13)), _one_plug_eventually,
             what="almost no dynamic friction: merges take 1e11 s"),
        Case("mu_s / mu_d = 1e6", _scene(mu_d=1e-7, mu_s=0.1, run=_log(1e8)),
             _one_plug_eventually),
        Case("N = 1", _scene(1, profile=_values([2.0])), _rigid),
        Case("N = 10^6", _scene(1_000_000, width=1e-6, run={"t_end": 1.0, "samples": 3}),
             _invariants_only, quick=False),
        Case("gaps 1e-15 .. 1e6", _scene(19, profile=_values(gaps), run=_log(1e9)),
             _one_plug_eventually, what="velocity gaps from 1e-15 to 1e6 in one profile"),
        Case("already one plug", _scene(profile=_values([3.0] * 20)), _rigid),
        Case("all at rest, held", _scene(profile=_values([0.0] * 20), pressure=5000.0),
             _at_rest, what="weight 2943 Pa below 2 mu_s P = 5000 Pa: jammed from the start"),
        Case("all at rest, not held", _scene(profile=_values([0.0] * 20), pressure=2000.0),
             _moves, what="weight 2943 Pa above 2 mu_s P = 2000 Pa"),
        Case("arrest after motion", _scene(profile=_values([1.0] * 20), gravity=0.0,
                                           run={"t_end": 10.0, "samples": 21}),
             _stops, what="g = 0: E7 stopping time"),
        Case("jam after motion", _scene(profile=_values([1.0] * 20), pressure=6000.0,
                                        run={"t_end": 2.0, "samples": 21}), _stops_or_jams,
             what="2 mu_d P above the weight: decelerates, stops, and the plates hold it"),
        Case("upward velocities", _scene(profile={"kind": "white", "mean": -5.0,
                                                  "amplitude": 1.0, "seed": 4}),
             _invariants_only),
        # P = 0 on an incline: every interface is at the same ratio, critical where
        # cot(a) = mu_s; a smaller tilt drives harder (body force g cos a) and slides
        Case("tilt 5 deg into sliding", _incline(crit - 5), _moves),
        Case("tilt just into sliding", _incline(crit - 0.01), _moves, compare=False,
             what="every interface overloaded by the same tiny ratio: the onset is "
                  "ambiguous, and another solver may pick another consistent answer"),
        Case("tilt at critical", _incline(crit), _invariants_only, compare=False,
             what="cot(a) = mu_s exactly: every interface at its bound; which way it goes "
                  "is rounding, so other solvers are not compared"),
        Case("tilt just short of critical", _incline(crit + 0.01), _at_rest),
        Case("tilt 5 deg short of critical", _incline(crit + 5), _at_rest),
        Case("P = 0", _scene(pressure=0.0), _free_fall),
        Case("random per-interface friction", _scene(
            mu_d=rng.uniform(0.1, 0.3, 21).round(6).tolist(),
            mu_s=rng.uniform(0.35, 0.6, 21).round(6).tolist()), _invariants_only),
        Case("P = 1e-9", _scene(pressure=1e-9), _invariants_only),
        Case("P = 1e9", _scene(pressure=1e9, run={"t_end": 1e-6, "samples": 11}),
             _invariants_only),
        Case("symmetric, simultaneous events", _scene(profile=_values(sym)), _symmetric),
        # a pipe (E12): shells round a smooth axis, the wall rough; R = N d = 0.2 m
        Case("pipe: N = 1", _scene(1, geometry="pipe", profile=_values([2.0])), _rigid,
             what="the central rod alone against the wall: g - 2 mu_d P / (rho R)"),
        Case("pipe: one plug", _scene(geometry="pipe", profile=_values([3.0] * 20)), _rigid),
        Case("pipe: jammed", _scene(geometry="pipe", profile=_values([0.0] * 20),
                                    pressure=3000.0), _at_rest,
             what="rho g R = 2943 Pa below 2 mu_s P = 3000 Pa: held by the wall"),
        Case("pipe: not held", _scene(geometry="pipe", profile=_values([0.0] * 20),
                                      pressure=2900.0), _moves,
             what="rho g R = 2943 Pa above 2 mu_s P = 2900 Pa"),
        Case("pipe: arrest after motion", _scene(geometry="pipe", profile=_values([1.0] * 20),
                                                 gravity=0.0, run={"t_end": 10.0, "samples": 21}),
             _stops, what="g = 0: stops at rho R V0 / (2 mu_d P)"),
        Case("pipe: white noise", _scene(geometry="pipe"), _invariants_only),
        # rate-dependent friction (E10): the regime boundaries of an incline, glass beads
        Case("mu(I): slope just below mu_s", _mui_incline(20.8, 20.0), _mui_arrests,
             solver="stepping", what="tan(theta) < mu_s: the flow stops and stays at rest"),
        Case("mu(I): slope just above mu_s", _mui_incline(21.0, 60.0), _mui_steady,
             solver="stepping", what="mu_s < tan(theta): the steady Bagnold profile"),
        Case("mu(I): slope just below mu_2", _mui_incline(32.7, 20.0), _mui_below_steady,
             solver="stepping", what="still steady below mu_2, approached slowly from below"),
        Case("mu(I): slope just above mu_2", _mui_incline(32.8, 20.0), _mui_accelerates,
             solver="stepping", what="tan(theta) > mu_2: accelerates without bound"),
        Case("mu(I): i_0 = 1e7", _scene(mu_d=None, friction={"law": "mu_of_i", "mu_2": 0.8,
                                                             "i_0": 1e7},
                                        run={"t_end": 1.0, "samples": 11, "dt": 5e-4}),
             _mui_constant_limit, solver="stepping",
             what="a huge i_0: constant friction at mu_s, to within about 1/i_0"),
        Case("packing: held by a dense start", _scene(
            profile=_values([0.0] * 20), pressure=2000.0, run={"t_end": 1.0, "samples": 11},
            packing={"phi_0": 0.64, "phi_c": 0.6, "dilatancy": 10.0}),
             _packing_held, solver="stepping",
             what="not held at mu_s (2943 Pa above 2000), held at mu_s + K (phi_0 - phi_c)"),
        Case("packing: K = 1e9", _scene(packing={"phi_0": 0.6 + 1e-12, "phi_c": 0.6,
                                                 "dilatancy": 1e9}),
             _packing_relaxed, solver="stepping",
             what="a stiff dilatancy: a slipping interface is at phi_c after one step"),
        Case("packing: a loose start compacts", _scene(packing={"phi_0": 0.56, "phi_c": 0.6,
                                                                "dilatancy": 2.0}),
             _packing_compacts, solver="stepping",
             what="phi_0 < phi_c: phi rises towards phi_c, never beyond, never back"),
    ]


def _packing_held(scene, res):
    phi = res.packing[0]
    return _ok(bool((res.velocity[0] == 0).all() and (phi == scene.packing.phi_0).all()),
               "at rest throughout, and every phi_0 kept bit for bit")


def _packing_relaxed(scene, res):
    phi = res.packing[0, -1, 1:-1]  # the internal interfaces, which all slipped
    err = float(np.abs(phi - scene.packing.phi_c).max() / scene.packing.phi_c)
    return _ok(err <= 1e-15 and np.isfinite(res.packing).all(),
               f"internal phi at phi_c to {err:.1e} at t_end")


def _packing_compacts(scene, res):
    phi, p = res.packing[0], scene.packing
    rise = np.diff(phi, axis=0)
    ok = bool((rise >= 0).all() and (phi <= p.phi_c * (1 + 1e-15)).all()
              and (phi >= p.phi_0).all())
    return _ok(ok, f"phi from {p.phi_0.min():g} rising to at most {phi.max():.6g} "
                   f"(phi_c = {p.phi_c:g}), never falling")


#: glass beads (Jop, Forterre and Pouliquen 2006): mu_s, mu_2, i_0
MUI_BEADS = (math.tan(math.radians(20.9)), math.tan(math.radians(32.76)), 0.279)


def _mui_incline(theta, t_end):
    mu_s, mu_2, i_0 = MUI_BEADS
    return _scene(20, width=1e-3, plate_a="smooth", plate_b="rough", tilt=90.0 - theta,
                  pressure=0.0, mu_d=None, mu_s=mu_s,
                  friction={"law": "mu_of_i", "mu_2": mu_2, "i_0": i_0},
                  profile={"kind": "white", "mean": 0.1, "amplitude": 0.02, "seed": 3},
                  run={"t_end": t_end, "samples": 11, "dt": 0.01})


def _mui_arrests(scene, res):
    return _ok(np.isfinite(res.convergence_time[0]) and (res.velocity[0, -1] == 0).all(),
               f"stops at {res.convergence_time[0]:.3g} s and stays at rest")


def _mui_steady(scene, res):
    from ..study import theory

    expect = theory.steady_incline(scene)
    err = float(np.abs(res.velocity[0, -1] - expect).max() / expect[0])
    return _ok(err < 1e-6, f"E10 profile at t_end to {err:.1e} of its surface velocity")


def _mui_below_steady(scene, res):
    from ..study import theory

    expect = theory.steady_incline(scene)
    v = res.velocity[0]
    gain = np.diff(v.mean(axis=1))
    return _ok(bool((v <= expect * (1 + 1e-12)).all() and (gain[1:] > 0).all()),
               f"rising, below the E10 profile (surface {v[-1, 0]:.3g} of {expect[0]:.3g} m/s)")


def _mui_accelerates(scene, res):
    mu_2 = float(scene.mu_2[-1])
    theta = math.radians(90.0 - scene.tilt)
    least = scene.gravity * math.cos(theta) * (math.tan(theta) - mu_2) * np.diff(scene.times)
    gain = np.diff(res.velocity[0].mean(axis=1))
    return _ok(bool((gain > least).all()),
               f"mean velocity gains at least g cos(theta) (tan(theta) - mu_2) per s "
               f"(smallest ratio {float((gain / least).min()):.3g})")


def _mui_constant_limit(scene, res):
    from ..solvers import stepping

    table = {k: v for k, v in scene.source.items() if k != "friction"}
    const = Scene.from_dict(dict(table, mu_d=table["mu_s"], run=dict(table["run"],
                                                                     solver="stepping")))
    ref = stepping.solve(const, res.initial_velocity)
    err = float(np.abs(res.velocity - ref.velocity).max() / np.abs(ref.velocity).max())
    return _ok(err < 1e-5, f"constant friction at mu_s to {err:.1e}")


def _log(t_end):
    return {"t_end": t_end, "samples": 21, "spacing": "log", "t_first": t_end * 1e-9}


def _incline(tilt):
    return _scene(40, plate_a="smooth", plate_b="rough", tilt=float(tilt), pressure=0.0,
                  mu_d=0.25, mu_s=0.4, profile=_values([0.0] * 40),
                  run={"t_end": 0.2, "samples": 5})


def _stops_or_jams(scene, res):
    ok, detail = _rigid(scene, res)
    return _ok(ok and (res.velocity[0, -1] == 0).all(), detail + ", then held at rest")


def _momentum_residual(dg):
    """Largest |dp - F dt| between consecutive event times, relative to |p| + |F dt|."""
    t, p, f = dg["time"], dg["momentum"], dg["external_force"]
    if t.size < 2:
        return 0.0
    dt = np.diff(t)
    dp = np.diff(p)
    impulse = f[:-1] * dt
    scale = np.abs(p[:-1]) + np.abs(p[1:]) + np.abs(impulse) + 1e-300
    return float(np.max(np.abs(dp - impulse) / scale))


@dataclass
class Compare:
    """How the catalogue runs a solver other than the exact one on a case."""

    name: str  # the solver's
    options: object  # options(scene) -> keywords of the solver's solve
    tol: float  # velocity error allowed, relative to the largest speed
    what: str  # the settings in words, for the table
    skip: object = None  # skip(scene) -> None, or why the solver is skipped here

    @property
    def description(self):
        return f"{self.name} at {self.what}, within {self.tol:g} of the exact solver"


def _regularized_skip(scene):
    if not np.all(scene.mu_s == scene.mu_d) or scene.layers > 1000:
        return "no static coefficient in this model"
    return None


#: solver name -> its catalogue settings (the exact solver is the reference)
COMPARE = Registry("compared solver", (
    Compare("stepping", lambda scene: {"dt": scene.t_end / 2000}, STEPPING_TOL,
            "dt = t_end/2000"),
    Compare("regularized", lambda scene: dict(eps=1e-4, method="LSODA", rtol=1e-8,
                                              atol=1e-12, wall_limit=60.0),
            REGULARIZED_TOL, "eps = 1e-4", _regularized_skip),
))


def run_case(case, solvers=("event", *COMPARE)):
    """Rows (dicts) of the check table for one case."""
    scene = Scene.from_dict(case.table)
    v0 = scene.initial_velocities(1)
    if case.solver != "event":
        return _run_other_reference(case, scene, v0, solvers)
    rows = []
    t0 = time.perf_counter()
    diag = scene.layers <= 10_000
    ref = event.solve(scene, v0, events=False, diagnostics=diag)
    seconds = time.perf_counter() - t0
    finite = bool(np.isfinite(ref.velocity).all())
    ok, detail = case.check(scene, ref)
    mom = _momentum_residual(ref.diagnostics) if diag else np.nan
    worst = float(ref.diagnostics["worst_static_ratio"].max()) if diag else np.nan
    good = ok and finite and (not diag or (mom <= MOMENTUM_TOL and worst <= 1 + STATIC_TOL))
    rows.append(dict(case=case.name, solver="event", passed=good, detail=detail,
                     momentum_residual=mom, static_violation=max(0.0, worst - 1.0),
                     count=int(ref.work_count[0]), seconds=seconds))
    # errors relative to the largest speed, or to g t_end where the exact answer is rest
    scale = max(np.abs(ref.velocity).max(), abs(scene.gz) * scene.t_end, 1e-300)
    for name in solvers:
        if name == "event":
            continue
        settings = COMPARE[name]
        skip = None if case.compare else "knife-edge case (see the case)"
        if skip is None and settings.skip is not None:
            skip = settings.skip(scene)
        if skip is not None:
            rows.append(dict(case=case.name, solver=name, passed=True, skipped=True,
                             detail=f"skipped: {skip}", momentum_residual=np.nan,
                             static_violation=np.nan, count=0, seconds=0.0))
            continue
        t0 = time.perf_counter()
        res = SOLVERS[name].solve(scene, v0, **settings.options(scene))
        seconds = time.perf_counter() - t0
        err = float(np.abs(res.velocity - ref.velocity).max() / scale)
        good = bool(np.isfinite(res.velocity).all()) and err <= settings.tol
        rows.append(dict(case=case.name, solver=name, passed=good,
                         detail=f"{settings.what}: velocity error {err:.1e} of the largest speed",
                         momentum_residual=np.nan, static_violation=np.nan,
                         count=int(res.work_count[0]), seconds=seconds))
    return rows


def _run_other_reference(case, scene, v0, solvers):
    """A case only ``case.solver`` can run (rate-dependent friction, [packing]): its own
    result is checked; the other solvers are reported as skipped."""
    rows = []
    for name in solvers:
        if name != case.solver:
            why = "[packing]" if scene.packing is not None else \
                f"friction.law = {scene.friction}"
            rows.append(dict(case=case.name, solver=name, passed=True, skipped=True,
                             detail=f"skipped: cannot run {why}",
                             momentum_residual=np.nan, static_violation=np.nan, count=0,
                             seconds=0.0))
            continue
        t0 = time.perf_counter()
        res = SOLVERS[name].solve(scene, v0)
        seconds = time.perf_counter() - t0
        ok, detail = case.check(scene, res)
        rows.append(dict(case=case.name, solver=name,
                         passed=ok and bool(np.isfinite(res.velocity).all()), detail=detail,
                         momentum_residual=np.nan, static_violation=np.nan,
                         count=int(res.work_count[0]), seconds=seconds))
    order = {name: k for k, name in enumerate(solvers)}
    return sorted(rows, key=lambda r: order[r["solver"]])


#: the variables of ``check.nc``: name -> (long_name, units, comment)
CHECK_VARS = {
    "row": ("row", "1", "one row per case and solver"),
    "case": ("case", None, "the case of the catalogue"),
    "solver": ("solver", None, "the solver that ran the case"),
    "detail": ("what was checked", None, "the check's figures, or why it was skipped"),
    "passed": ("case passed", None, "1 if the case passed (or was skipped), 0 if it failed"),
    "skipped": ("case skipped", None, "1 if the solver was not run on the case (see detail)"),
    "momentum_residual": ("momentum residual", "1", "largest |dp - F dt| / (|p| + |F dt|)"),
    "static_violation": ("static friction violation", "1",
                         "largest |q| / (mu_s P) - 1 inside clusters"),
    "seconds": ("run time", "s", "wall-clock time of the run"),
    "count": ("solver work", "1", "events (exact solver), steps (stepping) or "
              "right-hand-side evaluations (regularized)"),
}


def run(quick=False, echo=print):
    """Run the catalogue; returns the table as a dataset (one row per case and solver)."""
    rows = []
    for case in catalogue():
        if quick and not case.quick:
            continue
        for row in run_case(case):
            rows.append(row)
            echo(f"{_result(row['passed'], row.get('skipped', False))}  {row['case']:32s} "
                 f"{row['solver']:12s} {row['detail']}")
    data = {k: ("row", np.array([r[k] for r in rows], dtype=str)) for k in ("case", "solver",
                                                                          "detail")}
    data["passed"] = ("row", np.array([r["passed"] for r in rows], dtype=np.int8))
    data["skipped"] = ("row", np.array([r.get("skipped", False) for r in rows], dtype=np.int8))
    for k in ("momentum_residual", "static_violation", "seconds"):
        data[k] = ("row", np.array([r[k] for r in rows], dtype=float))
    data["count"] = ("row", np.array([r["count"] for r in rows], dtype=np.int64))
    ds = xr.Dataset(data, coords={"row": np.arange(len(rows), dtype=np.int32)})
    for name, meta in CHECK_VARS.items():
        ds[name].attrs = store.attrs(*meta)
    for name in ("passed", "skipped"):
        ds[name].attrs.update(flag_values=np.array([0, 1], dtype=np.int8), flag_meanings="no yes")
    ds.attrs = {"title": TITLE, "Conventions": store.CONVENTIONS,
                "source": store.SOURCE, "dvf_version": __version__, "quick": int(quick)}
    return ds


def _result(passed, skipped):
    return "skip" if skipped else ("pass" if passed else "FAIL")


def counts(ds):
    """``(passed, skipped, failed)`` rows of a check table (skipped ones are not passed)."""
    skipped = int(ds.skipped.sum())
    failed = int((ds.passed == 0).sum())
    return ds.sizes["row"] - skipped - failed, skipped, failed


def table(ds):
    lines = ["| case | solver | result | momentum residual | static violation | count | "
             "time (s) | detail |", "|" + "---|" * 8]
    for i in range(ds.sizes["row"]):
        r = ds.isel(row=i)
        mom, sv = r.momentum_residual.item(), r.static_violation.item()
        lines.append(f"| {r.case.item()} | {r.solver.item()} | "
                     f"{_result(r.passed.item(), r.skipped.item())} | "
                     f"{'-' if np.isnan(mom) else f'{mom:.1e}'} | "
                     f"{'-' if np.isnan(sv) else f'{sv:.1e}'} | {r['count'].item()} | "
                     f"{r.seconds.item():.2e} | {r.detail.item()} |")
    return "\n".join(lines)
