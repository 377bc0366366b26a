"""Work-precision benchmark (``dvf bench work-precision``): error against run time.

On a fixed set of scenes, each solver runs over a ladder of resolutions and is
compared with the exact event-driven solution of the same scene:

* ``stepping``: Moreau-Jean with ``dt`` from ``t_end/30`` down by factors of 10;
* ``regularized``: ``tanh(dv/eps)`` with ``eps`` = 1e-2, 1e-3, 1e-4 m/s through
  ``RK45``, ``LSODA`` and ``Radau`` (analytic Jacobians), ``rtol = eps/100``,
  ``atol = rtol/1000``, each run given at most ``limit`` seconds of wall time;
* ``solve-nivp`` (a peer, when installed): its backward Euler on the DAE of
  :mod:`dvf.peers` over the same ``dt`` ladder as ``stepping`` (the same
  scheme, so the two differ only in how each step is solved);
* ``event``: the exact solver itself, checked against its own full-split-check
  code path (an independent route through the kernel wherever the scene is
  merge-only; elsewhere both are the same and the error is 0), timed for one
  call and per member of a batch of 64 (the cost of a run in an ensemble).

One more scene, ``mu_of_i_incline``, has rate-dependent friction, which only the
stepping solver runs: a glass-bead incline at 25 degrees from rest, stepped over
the same ``dt`` ladder. With no exact solution of its transient, its errors are
against what is exact for it: the final profile against the discrete Bagnold
profile E10 (``final_error_max``; the steady state of the implicit step is exact
at any ``dt``, so this is the distance left to it at ``t_end`` and the solve
tolerance), and the measured relaxation time against E11's ``dt -> 0`` value
(``relaxation_time_error``: first order in ``dt``).

Errors: maximum and RMS velocity error over the output times relative to the
largest exact speed (for the jammed stack, which stays at rest, relative to
``g t_end``) (``velocity_error_max``, ``velocity_error_rms``), the final
time alone (``final_error_max``), relative error of ``convergence_time`` (inf
if one converged and the other did not), mean absolute error of the
``cluster_count`` history relative to N, and the fraction of interfaces (at
the output times) wrongly classified as stuck or sliding. Run time: the
minimum of ``repeat`` runs after a warm-up run (the regularized runs: one). The prox step is also timed against Condat's TV denoising
(``tvdcondat2013``) where weights are uniform, on random data and on the slow
case of Condat's 2013 algorithm.
"""

import math
import time

import numpy as np
import xarray as xr

from .. import store
from .._version import __version__
from ..errors import RunError
from ..scene import Scene
from ..solvers import event, regularized, stepping
from . import peers
from .event import best_of

#: the first line of the report (how a rerun knows the folder as its own)
REPORT_TITLE = "# dvf work-precision benchmark"

REG_METHODS = ("RK45", "LSODA", "Radau")
EPS = (1e-2, 1e-3, 1e-4)
BATCH = 64
TARGET = 1000  # exact at least this many times faster than the baseline (per member)


def _base(n, **kw):
    d = {"layers": n, "width": 1e-3, "density": 1500.0, "pressure": 100.0, "mu_d": 0.3,
         "mu_s": 0.5, "profile": {"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 7},
         "run": {"t_end": 1.0, "samples": 21}}
    d.update(kw)
    return d


def scenes():
    """The benchmark scenes: name -> scene table."""
    rng = np.random.default_rng(2026)
    mu_d = rng.uniform(0.2, 0.4, 101)
    mu_s = mu_d + rng.uniform(0.05, 0.3, 101)
    return {
        "white_100": _base(100),
        "white_1000": _base(1000),
        "parabola": _base(400, width=1.0 / 400, density=1.0, pressure=1.0,
                          profile={"kind": "parabola", "mean": 10.0, "curvature": 1.0},
                          run={"t_end": 0.004, "samples": 21}),
        "incline": _base(40, width=0.01, pressure=2000.0, mu_d=0.25, mu_s=0.4,
                         plate_a="smooth", tilt=30.0, onset="ratio",
                         profile={"kind": "values", "values": [0.0] * 40},
                         run={"t_end": 0.5, "samples": 21}),
        "random_friction": _base(100, mu_d=mu_d.round(6).tolist(), mu_s=mu_s.round(6).tolist()),
        # 100 coaxial shells round a smooth axis, the wall rough (docs/model.md, E12)
        "pipe_100": _base(100, geometry="pipe"),
        # a stack at rest that static friction holds and dynamic friction would not: its
        # weight (2943 Pa) is above the plates' 2 mu_d P = 2400 Pa, below 2 mu_s P = 4000 Pa
        "jammed": _base(20, width=0.01, pressure=4000.0, mu_d=0.3, mu_s=0.5,
                        profile={"kind": "values", "values": [0.0] * 20},
                        run={"t_end": 2.0, "samples": 21}),
    }


def _timed(fn, repeat):
    """Best of ``repeat`` runs after a warm-up run (compilation, caches)."""
    fn()
    return best_of(fn, repeat)


def _stuck(v, tol):
    """Interfaces 1..N-1 whose two layers move together (within ``tol``)."""
    return np.abs(np.diff(v, axis=-1)) <= tol


def errors(res, ref, tol=0.0, scale=None):
    """Error measures of ``res`` against the exact ``ref`` (both one member); velocity
    errors relative to ``scale`` (default: the largest exact speed)."""
    v, vr = res.velocity[0], ref.velocity[0]
    scale = scale or max(np.abs(vr).max(), 1e-300)
    diff = np.abs(v - vr) / scale
    t, tr = res.convergence_time[0], ref.convergence_time[0]
    if np.isnan(t) and np.isnan(tr):
        ct = 0.0
    elif np.isnan(t) or np.isnan(tr):
        ct = np.inf
    else:
        ct = abs(t - tr) / max(tr, 1e-300)
    n = v.shape[-1]
    return {
        "velocity_error_max": float(diff.max()),
        "velocity_error_rms": float(np.sqrt(np.mean(diff ** 2))),
        "final_error_max": float(diff[-1].max()),
        "convergence_time_error": float(ct),
        "cluster_count_error": float(np.mean(np.abs(res.observables["cluster_count"][0]
                                                    - ref.observables["cluster_count"][0])) / n),
        "misclassified_fraction": float(np.mean(_stuck(v, tol) != _stuck(vr, 0.0)))
        if n > 1 else 0.0,
    }


def run(limit=60.0, repeat=3, quick=False, echo=print):
    """Run the benchmark; returns ``(dataset, condat_rows)``."""
    rows = []
    tables = scenes()
    if quick:
        tables = {k: tables[k] for k in ("white_100", "incline", "jammed")}
    nivp = peers.available()
    if not nivp:
        echo("solve-nivp not installed (pip install -e '.[bench]'): its rows are skipped")
    for name, table in tables.items():
        scene = Scene.from_dict(table)
        v0 = scene.initial_velocities(1)
        t_ref, ref = _timed(lambda: event.solve(scene, v0, events=False), repeat)
        # the largest exact speed; for a stack that stays at rest, free fall's by t_end
        scale = (float(np.abs(ref.velocity).max()) or abs(float(scene.gz)) * scene.t_end
                 or peers.velocity_scale(scene, v0))
        full = event.solve(scene, v0, events=False, split_checks=True)
        err = errors(full, ref, scale=scale)
        rows.append(dict(scene=name, solver="event", method="exact", resolution=0.0,
                         seconds=t_ref, status="ok", **err))
        # the cost of one run in an ensemble: a batch in one call, per member (one call
        # for a single member is mostly the Python front end at these sizes)
        vb = scene.initial_velocities(BATCH)
        t_batch, _ = _timed(lambda: event.solve(scene, vb, events=False), repeat)
        rows.append(dict(scene=name, solver="event", method=f"exact, per member of {BATCH}",
                         resolution=0.0, seconds=t_batch / BATCH, status="ok", **err))
        echo(f"{name}: exact {t_ref:.2e} s for one call, {t_batch / BATCH:.2e} s per member "
             f"of a batch of {BATCH}; {int(ref.work_count[0])} events")
        ladder = [scene.t_end / 30 * 10.0 ** -k for k in range(4 if not quick else 3)]
        for dt in ladder:
            steps = scene.t_end / dt
            if steps * scene.layers > 5e8:
                continue
            sec, res = _timed(lambda: stepping.solve(scene, v0, dt=dt), repeat)
            rows.append(dict(scene=name, solver="stepping", method="moreau-jean",
                             resolution=dt, seconds=sec, status="ok",
                             **errors(res, ref, scale=scale)))
            echo(f"  stepping dt={dt:.1e}: {sec:.2e} s, velocity error "
                 f"{rows[-1]['velocity_error_max']:.1e}")
        for method in REG_METHODS:
            for eps in (EPS if not quick else EPS[:2]):
                rtol = eps / 100
                kw = dict(eps=eps, method=method, rtol=rtol, atol=rtol / 1000, wall_limit=limit)
                try:
                    sec, res = _timed(lambda: regularized.solve(scene, v0, **kw), 1)
                    err, status = errors(res, ref, tol=10 * eps, scale=scale), "ok"
                except RunError:
                    sec, status, err = limit, "over time limit", _no_errors()
                rows.append(dict(scene=name, solver="regularized", method=method,
                                 resolution=eps, seconds=sec, status=status, **err))
                echo(f"  regularized {method} eps={eps:.0e}: {status}, {sec:.2e} s, "
                     f"velocity error {rows[-1]['velocity_error_max']:.1e}")
        if nivp:
            rows += _nivp_rows(name, scene, v0, ref, ladder[:1] if quick else ladder, limit,
                               scale, echo)
    rows += _mui_rows(repeat, quick, echo)
    ds = _dataset(rows, limit)
    return ds, condat_comparison(echo, sizes=(4000, 16000) if quick else (4000, 16000, 64000))


#: the mu(I) scene: glass beads (Jop et al. 2006) at 25 degrees, 40 layers, from rest,
#: long enough (25 relaxation times) to reach E10 to the solve tolerance
MUI_SCENE = {"layers": 40, "width": 1e-3, "density": 1500.0, "pressure": 0.0,
             "mu_s": math.tan(math.radians(20.9)), "tilt": 65.0, "plate_a": "smooth",
             "plate_b": "rough", "profile": {"kind": "values", "values": [0.0] * 40},
             "friction": {"law": "mu_of_i", "mu_2": math.tan(math.radians(32.76)),
                          "i_0": 0.279},
             "run": {"t_end": 80.0, "samples": 21}}


def _mui_rows(repeat, quick, echo):
    """The mu(I) incline over the ``dt`` ladder: errors against E10 and E11."""
    from ..study import theory, verdicts

    scene = Scene.from_dict(MUI_SCENE)
    v0 = scene.initial_velocities(1)
    expect = theory.steady_incline(scene)
    tau = 1.0 / theory.relaxation_rate(scene)
    rows = []
    for dt in [scene.t_end / 30 * 10.0 ** -k for k in range(4 if not quick else 3)]:
        sec, res = _timed(lambda: stepping.solve(scene, v0, dt=dt), repeat)
        err = _no_errors()
        err["final_error_max"] = float(np.abs(res.velocity[0, -1] - expect).max() / expect[0])
        measured = verdicts.relaxation_times(np.asarray(scene.times), res.velocity, expect)[0]
        rows.append(dict(scene="mu_of_i_incline", solver="stepping", method="moreau-jean",
                         resolution=dt, seconds=sec, status="ok",
                         relaxation_time_error=abs(measured / tau - 1.0), **err))
        echo(f"mu_of_i_incline: stepping dt={dt:.1e}: {sec:.2e} s, final error against E10 "
             f"{err['final_error_max']:.1e}, relaxation time error "
             f"{rows[-1]['relaxation_time_error']:.1e}")
    return rows


def _no_errors():
    return dict.fromkeys(("velocity_error_max", "velocity_error_rms", "final_error_max",
                          "convergence_time_error", "cluster_count_error",
                          "misclassified_fraction"), np.nan)


def _nivp_rows(name, scene, v0, ref, ladder, limit, scale, echo):
    """solve-nivp's backward Euler (:mod:`dvf.peers`) over the ``dt`` ladder: one timed run
    per step (no compilation to warm up; seconds of Python per run); stops at the first
    step over the time limit."""
    rows = []
    tol = 1e-9 * peers.velocity_scale(scene, v0)
    for dt in ladder:
        t0 = time.perf_counter()
        try:
            res = peers.nivp_solve(scene, v0, dt=dt, wall_limit=limit)
            sec, status = time.perf_counter() - t0, "ok"
            err = errors(res, ref, tol=tol, scale=scale)
        except RunError as exc:
            over = "wall-clock" in str(exc)
            sec = time.perf_counter() - t0
            status, err = ("over time limit" if over else "did not converge"), _no_errors()
        rows.append(dict(scene=name, solver="solve-nivp", method="backward euler",
                         resolution=dt, seconds=sec, status=status, **err))
        echo(f"  solve-nivp dt={dt:.1e}: {status}, {sec:.2e} s, velocity error "
             f"{rows[-1]['velocity_error_max']:.1e}")
        if status == "over time limit":
            break
    return rows


#: the variables of ``work_precision.nc``: name -> (long_name, units, comment)
WP_VARS = {
    "run": ("run", "1", "one row per scene, solver and resolution"),
    "scene": ("scene", None, "the fixed scene of the benchmark"),
    "solver": ("solver", None, "the solver (or peer) that ran"),
    "method": ("method", None, "the solver's method"),
    "status": ("status", None, "ok, over time limit or did not converge"),
    "time_step": ("time step", "s", "dt of a stepping method (NaN for the others)"),
    "regularization": ("regularization velocity", "m s-1",
                       "eps of the regularized solver (NaN for the others)"),
    "seconds": ("run time", "s", "best wall-clock time of the repeated runs"),
    "velocity_error_max": ("largest velocity error", "1",
                           "largest error of the velocities at the output times, relative "
                           "to the largest exact speed (jammed stack: to g t_end)"),
    "velocity_error_rms": ("rms velocity error", "1", "root mean square error of the "
                           "velocities at the output times, relative as velocity_error_max"),
    "final_error_max": ("largest final velocity error", "1",
                        "largest velocity error at the last output time, relative"),
    "convergence_time_error": ("convergence time error", "1", "relative error of the time "
                               "to a single cluster (inf if only one of the two converged)"),
    "cluster_count_error": ("cluster count error", "1", "mean absolute error of the "
                            "cluster count at the output times, over N"),
    "misclassified_fraction": ("misclassified fraction", "1", "fraction of interfaces "
                               "whose stuck / slipping state differs from the exact one"),
    "relaxation_time_error": ("relaxation time error, E11", "1", "mu_of_i_incline: "
                              "relative error of the measured relaxation time against "
                              "E11 as dt -> 0 (NaN for the other scenes)"),
}


def _dataset(rows, limit):
    n = len(rows)
    data = {}
    for key in ("scene", "solver", "method", "status"):
        data[key] = ("run", np.array([r[key] for r in rows], dtype=str))
    for key in ("seconds", "velocity_error_max", "velocity_error_rms",
                "final_error_max", "convergence_time_error", "cluster_count_error",
                "misclassified_fraction", "relaxation_time_error"):
        data[key] = ("run", np.array([r.get(key, np.nan) for r in rows], dtype=float))
    # the resolution of the ladder has the units of its method: a time step or a velocity
    resolution = np.array([r["resolution"] for r in rows], dtype=float)
    regularized = np.array([r["solver"] == "regularized" for r in rows], dtype=bool)
    stepped = (resolution > 0) & ~regularized
    data["time_step"] = ("run", np.where(stepped, resolution, np.nan))
    data["regularization"] = ("run", np.where(regularized, resolution, np.nan))
    ds = xr.Dataset(data, coords={"run": np.arange(n, dtype=np.int32)})
    for key, meta in WP_VARS.items():
        ds[key].attrs = store.attrs(*meta)
    ds.attrs = {"title": "dvf work-precision benchmark", "Conventions": store.CONVENTIONS,
                "source": store.SOURCE, "dvf_version": __version__, "wall_limit": limit}
    return ds


def condat_comparison(echo=print, sizes=(4000, 16000, 64000)):
    """Our prox step against tvdcondat2013 (uniform weights): seconds on random-walk data
    and on the steep ramp that is slow for Condat's 2013 algorithm."""
    try:
        import TVDCondat2013 as tvd
    except ImportError:
        echo("tvdcondat2013 not installed (pip install dvf[bench]): Condat comparison skipped")
        return []
    from ..solvers.stepping import tv_prox, tv_work

    out = []
    rng = np.random.default_rng(1)
    for case in ("random walk, lambda = 2", "ramp, lambda = (0.3 N)^2/2 (slow for 2013)"):
        for n in sizes:
            y = np.cumsum(rng.normal(size=n)) if case.startswith("random") else np.arange(n, dtype=float)
            lam = 2.0 if case.startswith("random") else (0.3 * n) ** 2 / 2
            edges = np.full(n + 1, lam)
            edges[0] = edges[-1] = 0.0
            w = tv_work(n)
            res = np.empty(n)
            ours, _ = _timed(lambda: tv_prox(y, np.ones(n), edges, res, *w), 3)
            c13, r13 = _timed(lambda: tvd.tvd_2013(y, lam), 3)
            c17, r17 = _timed(lambda: tvd.tvd_2017(y, lam), 3)
            diff = max(np.abs(res - r13).max(), np.abs(res - r17).max()) / max(np.abs(y).max(), 1)
            out.append(dict(case=case, n=n, dvf=ours, condat2013=c13, condat2017=c17, diff=diff))
            echo(f"prox {case}, N = {n}: dvf {ours:.2e} s, Condat 2013 {c13:.2e} s, "
                 f"2017 {c17:.2e} s (max difference {diff:.1e})")
    return out


def figure(ds, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(ds.scene.values.tolist()))
    cols = 3
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4 * rows), squeeze=False)
    styles = {("event", "exact"): ("k", "*"),
              ("event", f"exact, per member of {BATCH}"): ("0.5", "*"),
              ("stepping", "moreau-jean"): ("C0", "o"),
              ("regularized", "RK45"): ("C1", "s"), ("regularized", "LSODA"): ("C2", "^"),
              ("regularized", "Radau"): ("C3", "D"),
              ("solve-nivp", "backward euler"): ("C4", "v")}
    for ax, name in zip(axes.flat, names):
        sub = ds.where(ds.scene == name, drop=True)
        if np.isfinite(sub.relaxation_time_error.values).any():  # mu(I): E10 and E11
            order = np.argsort(sub.seconds.values)
            for key, label, mk in (("final_error_max", "final profile vs E10", "o"),
                                   ("relaxation_time_error", "relaxation time vs E11", "s")):
                ax.loglog(sub.seconds.values[order],
                          np.maximum(sub[key].values[order], 1e-16), color="C0", marker=mk,
                          ls="-" if mk == "o" else "--", label=f"stepping: {label}")
            for dt, sec, err in zip(sub.time_step.values, sub.seconds.values,
                                    sub.relaxation_time_error.values):
                ax.annotate(f"dt={dt:.2g}", (sec, err), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
            ax.set_title(f"{name} (no exact solver: against E10 and E11)", fontsize=9)
            ax.set_xlabel("run time (s)")
            ax.set_ylabel("relative error (floor 1e-16)")
            ax.grid(True, which="major", alpha=0.3)
            ax.legend(fontsize=7)
            continue
        for (solver, method), (c, mk) in styles.items():
            sel = (sub.solver == solver) & (sub.method == method) & (sub.status == "ok")
            if not bool(sel.any()):
                continue
            err = np.maximum(sub.velocity_error_max.values[sel.values], 1e-16)
            sec = sub.seconds.values[sel.values]
            order = np.argsort(sec)
            exact = solver == "event"  # drawn on top: at rounding level it meets others
            ax.loglog(sec[order], err[order], color=c, marker=mk, label=f"{solver} {method}",
                      zorder=4 if exact else 2, markersize=10 if exact else 6)
        ax.set_title(name)
        ax.set_xlabel("run time (s)")
        ax.set_ylabel("max relative velocity error (floor 1e-16)")
        ax.grid(True, which="major", alpha=0.3)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    # one legend for every solver drawn in any exact-reference panel (a panel may hold
    # one that the first does not, the jammed stack's per-member exact runs say)
    seen = {}
    for ax in axes.flat:
        if ax.get_legend() is None:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(label, handle)
    axes.flat[0].legend(list(seen.values()), list(seen), fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(ds):
    """Per scene: the smallest run-time ratio regularized / exact over the regularized runs
    that finished, and the best error the regularized runs reached."""
    out = []
    for name in dict.fromkeys(ds.scene.values.tolist()):
        sub = ds.where(ds.scene == name, drop=True)
        ev = (sub.solver == "event").values
        if not ev.any():  # mu(I): no exact solver (see mui_table)
            continue
        exact = float(sub.seconds.values[ev][0])
        member = float(sub.seconds.values[ev][1])
        exact_err = float(sub.velocity_error_max.values[ev][0])
        reg = (sub.solver == "regularized").values & (sub.status == "ok").values
        ratio = float(np.min(sub.seconds.values[reg]) / exact) if reg.any() else np.nan
        ratio_m = float(np.min(sub.seconds.values[reg]) / member) if reg.any() else np.nan
        # the target, per error level: the regularized runs under TARGET x the exact
        # per-member time; below the smallest error any of them reaches, every baseline
        # run is at least TARGET x slower (inf: at every level)
        fast = reg & (sub.seconds.values < TARGET * member)
        target_below = (float(np.nanmin(sub.velocity_error_max.values[fast]))
                        if fast.any() else np.inf)
        best = float(np.nanmin(sub.velocity_error_max.values[reg])) if reg.any() else np.nan
        step = (sub.solver == "stepping").values
        best_step = float(np.nanmin(sub.velocity_error_max.values[step])) if step.any() else np.nan
        peer = (sub.solver == "solve-nivp").values & (sub.status == "ok").values
        ratio_p = float(np.min(sub.seconds.values[peer]) / member) if peer.any() else np.nan
        best_p = float(np.nanmin(sub.velocity_error_max.values[peer])) if peer.any() else np.nan
        # the same scheme solved two ways: solve-nivp over stepping at each dt both ran
        steps = sub.time_step.values
        same = [float(sub.seconds.values[peer & (steps == dt)][0] / sec)
                for dt, sec in zip(steps[step], sub.seconds.values[step])
                if (peer & (steps == dt)).any()]
        out.append(dict(scene=name, exact_seconds=exact, exact_member_seconds=member,
                        nivp_over_stepping=float(np.median(same)) if same else np.nan,
                        exact_error=exact_err, min_ratio=ratio, min_ratio_member=ratio_m,
                        target_below=target_below,
                        best_regularized_error=best,
                        best_stepping_error=best_step, min_ratio_nivp_member=ratio_p,
                        best_nivp_error=best_p))
    return out


def table(ds):
    lines = ["| scene | solver | method | dt or eps | run time (s) | max vel. error | "
             "RMS | final | T error | clusters err. | misclassified | status |",
             "|" + "---|" * 12]
    for i in range(ds.sizes["run"]):
        r = ds.isel(run=i)
        res = np.fmax(r.time_step.item(), r.regularization.item())  # the one that is not NaN
        lines.append("| " + " | ".join([
            str(r.scene.item()), str(r.solver.item()), str(r.method.item()),
            f"{res:.1e}" if np.isfinite(res) else "-",
            f"{r.seconds.item():.2e}"] + [f"{r[k].item():.1e}" for k in (
                "velocity_error_max", "velocity_error_rms", "final_error_max",
                "convergence_time_error", "cluster_count_error", "misclassified_fraction")]
            + [str(r.status.item())]) + " |")
    return "\n".join(lines)


def report(ds, condat, limit):
    """Markdown: the summary against the targets, the Condat comparison, the full table."""
    lines = [REPORT_TITLE, "",
             f"dvf {__version__}. Errors against the exact event-driven solution of each scene; "
             f"regularized runs were given {limit:g} s each. ![work-precision]"
             "(work_precision.png)", "",
             "## Exact solver against the regularised baseline", "",
             "Fastest regularized / exact: the quickest regularized run of the scene (its "
             "largest error) over the exact solver's time, for one call and per member of "
             f"a batch of {BATCH} (the cost of a run in an ensemble; the regularized "
             "solver integrates members one by one). "
             f"{TARGET}x holds below error: every regularized run whose error is below "
             f"this is at least {TARGET} times slower than the exact solver per member "
             "(the smallest error of the runs that are not).", "",
             "| scene | exact, one call (s) | exact, per member (s) | exact error | "
             "fastest regularized / exact (one call) | (per member) | "
             f"{TARGET}x holds below error | "
             "best regularized error | best stepping error | fastest solve-nivp / exact "
             "(per member) | best solve-nivp error | solve-nivp / stepping, same dt "
             "(median) |", "|" + "---|" * 12]
    for r in summary(ds):
        below = ("every level" if r["target_below"] == np.inf
                 else f"{r['target_below']:.1e}")
        lines.append(f"| {r['scene']} | {r['exact_seconds']:.2e} | "
                     f"{r['exact_member_seconds']:.2e} | {r['exact_error']:.1e} | "
                     f"{r['min_ratio']:.3g} | {r['min_ratio_member']:.3g} | {below} | "
                     f"{r['best_regularized_error']:.1e} | {r['best_stepping_error']:.1e} | "
                     f"{r['min_ratio_nivp_member']:.3g} | {r['best_nivp_error']:.1e} | "
                     f"{r['nivp_over_stepping']:.3g} |")
    if condat:
        lines += ["", "## Prox step against Condat's TV denoising (tvdcondat2013)", "",
                  "| data | N | dvf (s) | Condat 2013 (s) | Condat 2017 (s) | max difference |",
                  "|---|---|---|---|---|---|"]
        for c in condat:
            lines.append(f"| {c['case']} | {c['n']} | {c['dvf']:.2e} | {c['condat2013']:.2e} | "
                         f"{c['condat2017']:.2e} | {c['diff']:.1e} |")
    mui = mui_table(ds)
    if mui:
        lines += ["", "## Rate-dependent friction: the mu(I) incline", "",
                  "No exact solver runs mu(I) friction, so the errors are against what is "
                  "exact: the profile at t_end against the discrete Bagnold profile E10, "
                  "and the measured relaxation time against E11 (dt -> 0).", "", mui]
    lines += ["", "## Every run", "", table(ds), ""]
    return "\n".join(lines)


def mui_table(ds):
    """The mu(I) rows as a markdown table ('' if there are none)."""
    rows = np.isfinite(ds.relaxation_time_error.values)
    if not rows.any():
        return ""
    lines = ["| dt (s) | run time (s) | final profile vs E10 | relaxation time vs E11 |",
             "|---|---|---|---|"]
    for i in np.nonzero(rows)[0]:
        r = ds.isel(run=int(i))
        lines.append(f"| {r.time_step.item():.2g} | {r.seconds.item():.2e} | "
                     f"{r.final_error_max.item():.1e} | {r.relaxation_time_error.item():.1e} |")
    return "\n".join(lines)
