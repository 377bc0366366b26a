"""``dvf run``: the netCDF round trip, provenance, and refusal of bad input (exit 2)."""

import json
import re
import tomllib
import math
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

import dvf
from dvf import store
from dvf.cli import main
from helpers import assert_cf

GOOD = """\
layers = 40
width = 0.01
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
tilt = 5.0

[profile]
kind = "white"
mean = 2.0
amplitude = 1.0
seed = 42

[run]
t_end = 5.0
samples = 21
spacing = "log"
"""


def _write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_run_round_trip_equals_simulate(tmp_path):
    scene = _write(tmp_path, GOOD)
    out = tmp_path / "out.nc"
    res = _invoke(["run", scene, "-o", out, "--member", 3, "--forces"])
    assert res.exit_code == 0, res.output
    with xr.open_dataset(out) as ds:
        ds.load()
    ref = dvf.simulate(scene, member=3, forces=True, history=ds.attrs["history"])
    xr.testing.assert_identical(ds, ref)
    # the contract of docs/formats.md: names, units, long names, provenance
    for name in ("velocity", "mass", "body_force", "pressure", "mu_s", "mu_d", "cluster_count",
                 "plug_count", "max_plug_width", "extremal_plug_count", "extremal_plug_width",
                 "event_time", "event_kind", "event_interface", "t", "layer", "interface",
                 "event"):
        assert name in ds.variables, name
        assert "long_name" in ds[name].attrs, name
        assert ("units" in ds[name].attrs) == (ds[name].dtype.kind != "U"), name
    assert ds.velocity.dims == ("t", "layer")
    assert list(ds.event.values) == list(range(ds.sizes["event"]))
    assert list(ds.layer.values) == list(range(1, 41))
    assert list(ds.interface.values) == list(range(0, 41))
    for key in ("convergence_time", "ambiguous_onsets", "solver", "dvf_version", "history",
                "Conventions", "source", "scene", "seed", "member"):
        assert key in ds.attrs, key
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ: dvf run .*", ds.attrs["history"])
    assert " -q" not in ds.attrs["history"]
    assert ds.attrs["dvf_version"] == dvf.__version__
    assert ds.attrs["seed"] == 42 and ds.attrs["member"] == 3
    assert set(ds.event_kind.values) <= {"merge", "cross", "split", "stick", "release"}
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("options", [[], ["--forces"], ["--no-events"]])
def test_run_datasets_pass_the_cf_checker_and_select_by_name(tmp_path, options):
    """compliance-checker --test=cf:1.10 finds nothing (errors or warnings); every
    dimension selects by name; long names are short (they label plots), the longer
    explanation is in comment; integers stay integers."""
    out = tmp_path / "out.nc"
    res = _invoke(["run", _write(tmp_path, GOOD), "-o", out, "-q", *options])
    assert res.exit_code == 0, res.output
    assert_cf(out)
    with xr.open_dataset(out) as ds:
        for dim in ds.dims:
            assert ds.sel({dim: ds[dim].values[-1]}).sizes.get(dim) is None, dim
        for name, var in ds.variables.items():
            assert len(var.attrs["long_name"]) <= store.LONG_NAME_MAX, name
        assert ("interface_force" in ds) == ("--forces" in options)
        assert ("event" in ds.dims) == ("--no-events" not in options)
        for name in ("cluster_count", "layer", "interface") + (
                ("event", "event_interface") if "event" in ds.dims else ()):
            assert ds[name].dtype.kind == "i", name
        assert "standard_name" not in ds.t.attrs and ds.t.attrs["units"] == "s"
        assert ds.velocity.sel(t=ds.t.values[3]).dims == ("layer",)


def test_console_script_runs(tmp_path):
    scene = _write(tmp_path, GOOD)
    out = tmp_path / "out.nc"
    proc = subprocess.run([sys.executable, "-m", "dvf.cli", "run", str(scene), "-o", str(out),
                           "-q"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert out.exists()


#: GOOD's top-level friction lines, and the same scene under mu(I) (mu_d removed)
MU_D = "mu_d = 0.3\nmu_s = 0.5\ntilt = 5.0\n"
MU_OF_I = 'mu_s = 0.5\ntilt = 5.0\n[friction]\nlaw = "mu_of_i"\nmu_2 = 0.64\ni_0 = 0.279\n'

BAD = [
    ("layers = 40", "layers = 0", "layers"),
    ("layers = 40", "layers = 4.5", "layers"),
    ("width = 0.01", "width = -0.01", "width"),
    ("width = 0.01", "width = nan", "width"),
    ("density = 1500.0", "density = inf", "density"),
    ("density = 1500.0", "density = [1.0, 2.0]", "density"),
    ("pressure = 100.0", "pressure = -1.0", "pressure"),
    ("mu_d = 0.3", "mu_d = 0.6", "mu_d"),
    ("mu_d = 0.3", "mu_d = [0.1, 0.2]", "mu_d"),
    ("mu_s = 0.5", 'mu_s = "high"', "mu_s"),
    ("tilt = 5.0", "tilt = 95.0", "tilt"),
    ("tilt = 5.0", 'tilt = 5.0\ngeometry = "pipe"', "tilt"),
    ("tilt = 5.0", 'tilt = 0.0\ngeometry = "pipe"\nplate_a = "rough"', "plate_a"),
    ("tilt = 5.0", 'tilt = 0.0\ngeometry = "tube"', "geometry"),
    ("tilt = 5.0", "tilt = 5.0\ncolour = 1", "colour"),
    ("seed = 42", "seed = 42\nhurst = 0.5", "profile.hurst"),
    ('kind = "white"', 'kind = "pink"', "profile.kind"),
    ("t_end = 5.0", "t_end = 0.0", "run.t_end"),
    ('spacing = "log"', 'spacing = "log"\ndt = 0.1', "run.dt"),
    ("samples = 21", "samples = 0", "run.samples"),
    ("t_end = 5.0", 't_end = 5.0\nsolver = "magic"', "run.solver"),
    ("tilt = 5.0\n", "tilt = 5.0\n[friction]\ngrain_size = 0.001\n", "friction.grain_size"),
    ("tilt = 5.0\n", "tilt = 5.0\n[friction]\nsolid_fraction = 0.6\n", "friction.solid_fraction"),
    (MU_D, MU_OF_I + "grain_size = 0.0\n", "friction.grain_size"),
    (MU_D, MU_OF_I + "grain_size = -1e-3\n", "friction.grain_size"),
    (MU_D, MU_OF_I + "grain_size = 0.41\n", "friction.grain_size"),
    (MU_D, MU_OF_I + 'grain_size = "fine"\n', "friction.grain_size"),
    (MU_D, MU_OF_I + "solid_fraction = 0.0\n", "friction.solid_fraction"),
    (MU_D, MU_OF_I + "solid_fraction = 1.01\n", "friction.solid_fraction"),
    (MU_D, MU_OF_I + "solid_fraction = nan\n", "friction.solid_fraction"),
    ("t_end = 5.0", 't_end = 10.0\nsolver = "stepping"\ndt = 1e-19', "run.dt"),
    ("t_end = 5.0", 't_end = 10.0\nsolver = "stepping"\ndt = 1e-17', "run.dt"),
    ("t_end = 5.0", "t_end = 5.0\nmax_events = 1000000000000000000000000000000",
     "run.max_events"),
    ("t_end = 5.0", "t_end = 5e-324", "run.t_end"),
    ("density = 1500.0", "density = 5e-324", "density"),
    (MU_D, MU_OF_I.replace("mu_2 = 0.64", "mu_2 = 1e308"), "friction.mu_2"),
    ("tilt = 5.0\n", "tilt = 5.0\n[packing]\nphi_0 = 1.2\nphi_c = 0.58\ndilatancy = 1.0\n",
     "packing.phi_0"),
    ("tilt = 5.0\n", "tilt = 5.0\n[packing]\nphi_0 = 0.5\nphi_c = 0.58\ndilatancy = 5.0\n",
     "packing.dilatancy"),
    ("tilt = 5.0\n", "tilt = 5.0\n[packing]\nphi0 = 0.6\nphi_c = 0.58\ndilatancy = 1.0\n",
     "packing.phi0"),
]


@pytest.mark.parametrize("old,new,key", BAD,
                         ids=[b[2] + ":" + b[1].strip().splitlines()[-1][:20] for b in BAD])
def test_bad_scene_exits_2_naming_the_key_and_writes_nothing(tmp_path, old, new, key):
    assert old in GOOD
    scene = _write(tmp_path, GOOD.replace(old, new, 1))
    out = tmp_path / "out.nc"
    res = _invoke(["run", scene, "-o", out])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert key in lines[0], lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml"]
    assert "Warning" not in res.stderr


def test_the_mu_of_i_variant_of_the_good_scene_is_good(tmp_path):
    """The BAD cases built on MU_OF_I are refused for their one key, not for the rest."""
    scene = dvf.load_scene(_write(tmp_path, GOOD.replace(MU_D, MU_OF_I + "grain_size = 4e-4\n"
                                                         "solid_fraction = 0.6\n")))
    assert scene.friction == "mu_of_i" and scene.grain_size == 4e-4 and scene.solid_fraction == 0.6


@pytest.mark.parametrize("typo,meant", [("mu_dd = 0.3", "mu_d"), ("presure = 1.0", "pressure"),
                                        ("[profile]\nkind = \"white\"\nsed = 3", "seed")])
def test_a_mistyped_key_gets_a_suggestion(tmp_path, typo, meant):
    text = GOOD.replace("[profile]", typo.split("\n")[0] + "\n[profile]") if "\n" not in typo \
        else GOOD.replace("seed = 42", typo.rsplit("\n", 1)[1])
    res = _invoke(["run", _write(tmp_path, text), "-o", tmp_path / "o.nc"])
    assert res.exit_code == 2 and f"(did you mean {meant}?)" in res.stderr, res.stderr


def test_mu_d_above_mu_s_at_one_interface_is_named(tmp_path):
    mu_d = [0.3] * 41
    mu_d[17] = 0.7
    text = GOOD.replace("mu_d = 0.3", "mu_d = " + str(mu_d))
    res = _invoke(["run", _write(tmp_path, text), "-o", tmp_path / "o.nc"])
    assert res.exit_code == 2
    assert "mu_d[17]" in res.stderr and "interface 17" in res.stderr


def test_smooth_plate_with_friction_is_refused(tmp_path):
    mu_s = [0.5] * 41
    text = GOOD.replace("mu_s = 0.5", "mu_s = " + str(mu_s) + '\nplate_a = "smooth"')
    res = _invoke(["run", _write(tmp_path, text), "-o", tmp_path / "o.nc"])
    assert res.exit_code == 2
    assert "mu_s[0]" in res.stderr


@pytest.mark.parametrize("problem", ["missing", "broken", "outdir", "isdir"])
def test_bad_files_exit_2(tmp_path, problem):
    scene = _write(tmp_path, GOOD if problem != "broken" else "layers = = 3")
    out = tmp_path / "out.nc"
    if problem == "missing":
        scene = tmp_path / "nope.toml"
    if problem == "outdir":
        out = tmp_path / "no" / "such" / "out.nc"
    if problem == "isdir":
        out = tmp_path
    res = _invoke(["run", scene, "-o", out])
    assert res.exit_code == 2, res.output
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out.nc").exists()


def test_runaway_event_count_is_a_clear_error(tmp_path):
    text = GOOD.replace("samples = 21", "samples = 21\nmax_events = 10")
    out = tmp_path / "out.nc"
    res = _invoke(["run", _write(tmp_path, text), "-o", out])
    assert res.exit_code == 1
    assert "max_events" in res.stderr
    assert not out.exists()


def test_python_api_raises_input_error_naming_key():
    with pytest.raises(dvf.InputError) as err:
        dvf.Scene.from_dict({"layers": 3, "width": 1.0, "density": 1.0, "pressure": 1.0,
                             "mu_d": 0.1, "mu_s": 0.2, "profile": {"kind": "values",
                                                                   "values": [1.0, math.nan, 2.0]},
                             "run": {"t_end": 1.0}})
    assert err.value.key == "profile.values[1]"


def test_demo_job_runs_a_sweep_fits_it_and_reports(tmp_path):
    out = tmp_path / "demo"
    res = _invoke(["demo", "-o", out, "--members", 5, "--layers", 100, "--workers", 1])
    assert res.exit_code == 0, res.output
    report = (out / "report.md").read_text()
    for name in ("growth.png", "convergence.png", "scaling.png"):
        assert f"]({name})" in report
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds.sizes["member"] == 5 and ds.sizes["layers"] == 3
        assert ds.member.attrs["standard_name"] == "realization"
    with xr.open_dataset(out / "sweep.fits.nc") as fits:
        assert fits["beta"].dims == ("profile_kind", "layers")
        assert fits["beta_predicted"].sel(profile_kind="white").values.tolist() == [2.0] * 3
    # the graded check in the report matches eq. (8)
    assert "relative difference" in report


def test_progress_bar_appears_after_its_delay_and_completes(capsys):
    from dvf.cli import Progress

    quiet = Progress(members=2, delay=3600.0)
    quiet(0, 2, 0.5, 100)
    assert quiet.bar.bar is None  # short work shows nothing
    bar = Progress(members=2, delay=0.0)
    bar(0, 2, 0.5, 100)
    bar(1, 2, 0.5, 200)
    assert bar.bar.pos == 750
    bar.close()
    assert "simulating" in capsys.readouterr().err


def test_the_remaining_time_is_measured_on_this_runs_own_work():
    """Work shown as done at the start (a resumed sweep) is not in the estimate, nor is
    the wait before the first advance, and a burst of results gives none."""
    from dvf.cli.progress import WINDOW, Eta

    eta = Eta()
    assert eta.remaining(0, 100) is None
    eta.add(60, now=10.0)  # the first advance: the clock starts here
    assert eta.remaining(60, 100) is None
    assert WINDOW > 0.5
    eta.add(61, now=10.5)  # on the even rate, but too little measured for one yet
    assert eta.remaining(61, 100) is None
    for k in range(2, 21):  # then 2 a second, evenly: 60 .. 100 takes 20 s in all
        eta.add(60 + 2 * k, now=10.0 + k)
        assert eta.remaining(60 + 2 * k, 100) == pytest.approx(20.0 - k, rel=0.03)


@pytest.mark.parametrize("exponent", [0.5, 1.0, 1.5])
def test_a_cost_that_follows_a_power_of_the_work_done_is_carried_forward(exponent):
    """Where the time taken for work x is a power of it, T = 30 (x / 1000)^b (b < 1: each
    unit cheaper than the last, as in a mu(I) channel whose plugs grow), the estimate,
    from 10% of the work and 2 s on, lies between the latest rate times the work left
    and the power law's own time left, as far from each as DAMPING puts it (in the
    exponent), to 3%; for an even cost (b = 1) both are the time left, and so is the
    estimate, to 3%. The latest span's mean cost lags the cost at its end, and the
    bracket is taken about that rate. The exponent stays within EXPONENT whatever the
    history (a stall: no runaway)."""
    from dvf.cli.progress import DAMPING, EXPONENT, Eta

    eta = Eta()
    total = 30.0
    eta.add(0, now=0.0)  # the first advance: the clock starts at no work done
    steps = np.linspace(0.0, 1.0, 601)[1:] ** (1.0 / exponent)  # equal times apart
    checked = 0
    for share in steps:
        now = total * share ** exponent
        eta.add(1000 * share, now=now)
        left = eta.remaining(1000 * share, 1000)
        if share >= 0.1 and now >= 2.0 and total - now > 1.0:
            (t0, p0), (t1, p1) = eta.window()
            cost, x = (t1 - t0) / (p1 - p0), 1000 * share
            e = 1 + DAMPING * (exponent - 1)
            assert left == pytest.approx(cost * x * ((1000 / x) ** e - 1) / e, rel=0.03)
            even, law = cost * (1000 - x), cost * x * ((1000 / x) ** exponent - 1) / exponent
            assert min(even, law) * 0.97 <= left <= max(even, law) * 1.03
            if exponent == 1.0:
                assert left == pytest.approx(total - now, rel=0.03)
            checked += 1
    assert checked > 300
    stall = Eta()
    stall.add(0, now=0.0)
    stall.add(500, now=0.1)  # half the work at once, then a slow second half
    stall.add(510, now=10.0)
    rate = 9.9 / 10  # s a unit over the latest span
    e = 1 + DAMPING * (EXPONENT[1] - 1)
    bound = rate * 510 * ((1000 / 510) ** e - 1) / e
    assert stall.remaining(510, 1000) == pytest.approx(bound)


_CHANNEL = {"width": 1e-3, "density": 1.0, "pressure": 1.0, "mu_d": 0.3, "mu_s": 0.5}


def test_a_runs_dataset_is_made_without_importing_anything_new():
    """``dvf run`` imports what its dataset needs before its bar starts
    (store.load_dataset_modules), so the bar ends when the work does: making the
    dataset afterwards imports no module (xarray's first variable imported dask.array,
    a quarter of a second after the bar reached 100%). In a fresh interpreter, where
    nothing else has imported it."""
    code = """
import sys
import dvf
from dvf import api, store
sc = dvf.Scene.from_dict({"layers": 50, "width": 1e-3, "density": 1.0, "pressure": 1.0,
                          "mu_d": 0.3, "mu_s": 0.5, "profile": {"kind": "white"},
                          "run": {"t_end": 1.0}})
result = api.run_members(sc, seed=0, first=0, velocity=False, forces=False, events=False)
assert "dask.array" not in sys.modules
store.load_dataset_modules()
before = set(sys.modules)
store.run_dataset(sc, result)
print(sorted(set(sys.modules) - before))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]", out


# The slice: for the exact solver far shorter than any kernel call, so every call runs
# its floor of 1024 events and the number of reports does not hang on how fast the
# solver or the machine is (at 0.002 s a faster queue once left 9 reports of 60000
# merges); the stepper's floor is one step, so it gets a slice of about 200 reports.
@pytest.mark.parametrize("solver,table,members,slice_s", [
    # merge-only: N - 1 merges to go; log-spaced output, where simulated time is no
    # measure of work at all (nearly every event happens in the first 1% of it)
    ("event", dict(_CHANNEL, layers=60000, profile={"kind": "white", "mean": 3.0},
                   run={"t_end": 10.0, "samples": 30, "spacing": "log"}), 1, 1e-7),
    # splits possible (an incline): the mean events of the members already done
    ("event", dict(_CHANNEL, layers=10000, tilt=10.0, profile={
        "kind": "random_walk", "mean": 0.0, "amplitude": 0.01}, run={"t_end": 1.0}), 4,
     1e-7),
    ("stepping", dict(_CHANNEL, layers=300, profile={"kind": "white", "mean": 3.0},
                      run={"t_end": 1.0, "solver": "stepping", "dt": 1e-4}), 2, 3e-4),
])
def test_solvers_report_progress_that_rises_with_their_work(monkeypatch, solver, table,
                                                            members, slice_s):
    """The fraction the bar shows is, at every report past 10% of the work, within a
    factor of 2 of the share of work (events or steps) done, and never falls: click's
    ETA, the remaining share at the mean rate so far, then follows the work (how
    close it comes in seconds is measured by scripts/progress_eta.py, not here)."""
    from dvf.solvers import SOLVERS, base

    monkeypatch.setattr(base, "SLICE_SECONDS", slice_s)  # many reports in a short run
    sc = dvf.Scene.from_dict(table)
    from dvf.solvers import event

    if solver == "event":
        assert event.can_split(sc) == ("tilt" in table)
    calls = []
    res = SOLVERS[solver].solve(sc, sc.initial_velocities(members), velocity=False,
                                 progress=lambda *a: calls.append(a))
    shown = np.array([(done + share) / total for done, total, share, _ in calls])
    # the work: events or steps; each member's set-up of the exact solver counts as
    # SETUP_EVENTS_PER_LAYER x N events (it is done by the first report)
    setup = event.SETUP_EVENTS_PER_LAYER * sc.layers if solver == "event" else 0.0
    done = [min(d + 1, members) for d, *_ in calls]
    work = ((np.array([w for *_, w in calls]) + setup * np.array(done))
            / (res.work_count.sum() + setup * members))
    assert len(calls) >= 10 and calls[-1][:2] == (members, members) and shown[-1] == 1.0
    assert np.all(np.diff(shown) >= 0), shown
    late = work >= 0.1
    assert late.sum() >= 5
    ratio = shown[late] / work[late]
    assert ratio.min() >= 0.5 and ratio.max() <= 2.0, ratio


def test_a_share_of_work_that_is_a_guess_is_reported_as_one(monkeypatch):
    """Where clusters can split, the exact solver's share of a member's work is a guess
    until a member has finished (events over N - 1): a progress callable that takes
    ``known`` hears False until then and True after, and True throughout a merge-only
    run; one that does not take it gets the four arguments of the contract."""
    from dvf.solvers import SOLVERS, base

    monkeypatch.setattr(base, "SLICE_SECONDS", 1e-7)  # a report every kernel call
    runs = {"incline": dict(_CHANNEL, layers=3000, tilt=10.0, profile={
        "kind": "random_walk", "mean": 0.0, "amplitude": 0.01}, run={"t_end": 1.0}),
            "channel": dict(_CHANNEL, layers=3000, profile={"kind": "white", "mean": 3.0},
                            run={"t_end": 10.0})}
    heard = {}
    for name, table in runs.items():
        sc = dvf.Scene.from_dict(table)
        calls = []
        SOLVERS["event"].solve(sc, sc.initial_velocities(3), velocity=False,
                               progress=lambda d, t, s, w, known: calls.append((d, known)))
        heard[name] = calls
    first = [known for done, known in heard["incline"] if done == 0]
    later = [known for done, known in heard["incline"] if done > 0]
    assert first and not any(first) and later and all(later)
    assert all(known for _, known in heard["channel"])
    plain = []
    sc = dvf.Scene.from_dict(runs["incline"])
    SOLVERS["event"].solve(sc, sc.initial_velocities(1), velocity=False,
                           progress=lambda *a: plain.append(len(a)))
    assert set(plain) == {4}


def test_a_bar_whose_share_is_a_guess_says_the_time_left_is_unknown(monkeypatch, tmp_path):
    """``known=False`` from the solver: the bar shows no remaining time and says why
    (its log has no estimate), and one again once the share is known."""
    from dvf.cli import Progress
    from dvf.cli import common, progress

    monkeypatch.setattr(progress, "WINDOW", 0.0)  # a rate from the second advance on
    log = tmp_path / "bar.log"
    monkeypatch.setenv("DVF_PROGRESS_LOG", str(log))
    bar = Progress(members=2, delay=0.0)
    for k in range(1, 5):
        bar(0, 2, 0.2 * k, 100 * k, known=False)
        time.sleep(0.01)
        assert not bar.bar.bar.eta_known and bar.bar.item() == common.UNKNOWN
    assert all(line.split()[2] == "nan" for line in log.read_text().splitlines())
    for k in range(1, 5):
        bar(1, 2, 0.2 * k, 500 + 100 * k)
        time.sleep(0.01)
    assert bar.bar.bar.eta_known and bar.bar.item() is None
    assert log.read_text().splitlines()[-1].split()[2] != "nan"
    bar.close()
    assert len(common.UNKNOWN) <= 26  # with the bar and its percentage, 79 columns


def test_written_file_has_the_usual_permissions(tmp_path):
    import os
    import stat

    out = tmp_path / "out.nc"
    res = _invoke(["run", _write(tmp_path, GOOD), "-o", out, "-q"])
    assert res.exit_code == 0
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask


def _commands(group, prefix=()):
    import click

    for name, cmd in group.commands.items():
        yield prefix + (name,), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, prefix + (name,))


def test_every_command_takes_dash_h_and_every_option_has_help():
    runner = CliRunner()
    seen = 0
    for path, cmd in [((), main)] + list(_commands(main)):
        res = runner.invoke(main, [*path, "-h"])
        assert res.exit_code == 0 and "Usage:" in res.output, (path, res.output)
        for param in cmd.params:
            if getattr(param, "param_type_name", "") == "option" and param.name != "help":
                assert param.help, f"dvf {' '.join(path)} {param.opts[0]} has no help"
                seen += 1
    assert seen > 30


def test_quiet_sweep_prints_only_its_result(tmp_path):
    from dvf.study import demo

    path = tmp_path / "s.toml"
    path.write_text(demo.SWEEP.format(members=2, layers=20, grid=[10, 20]))
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(tmp_path / "o.nc"), "-q",
                                    "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert res.stderr == "" and res.stdout.strip() == str(tmp_path / "o.nc")


def test_quiet_run_prints_only_its_result(tmp_path):
    """One output convention: the result (the file written) on stdout, also with -q;
    the summary and progress on stderr, which -q silences."""
    scene = _write(tmp_path, GOOD)
    res = _invoke(["run", scene, "-o", tmp_path / "o.nc", "-q"])
    assert res.exit_code == 0 and res.stderr == "", res.output
    assert res.stdout.strip() == str(tmp_path / "o.nc")
    loud = _invoke(["run", scene, "-o", tmp_path / "p.nc"])
    assert loud.stdout.strip() == str(tmp_path / "p.nc") and "layers" in loud.stderr


def test_history_lines_are_stamped_and_record_only_options_that_took_effect(tmp_path):
    import click

    from dvf.cli import command_history

    @click.command()
    @click.option("--workers", default=2)
    @click.option("--threads-per-worker", default=1)
    @click.option("--scheduler", default=None)
    @click.option("-q", "--quiet", is_flag=True)
    def fake(workers, threads_per_worker, scheduler, quiet):
        click.echo(command_history())

    local = CliRunner().invoke(fake, ["--workers", "3"]).output
    remote = CliRunner().invoke(fake, ["--workers", "3", "--scheduler", "tcp://h:1", "-q"]).output
    assert re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ: dvf fake ", local)
    assert "--workers 3" in local and "--threads-per-worker 1" in local
    assert "--workers" not in remote and "--threads-per-worker" not in remote
    assert "--scheduler tcp://h:1" in remote and "-q" not in remote


def test_simulate_names_its_scene_in_the_history(tmp_path):
    path = _write(tmp_path, GOOD)
    assert repr(str(path)) in dvf.simulate(path).attrs["history"]
    sc = dvf.load_scene(path)
    assert f"SHA-256 {sc.digest()}" in dvf.simulate(sc).attrs["history"]


def test_key_value_overrides_set_scene_keys_as_the_file_would(tmp_path):
    """dvf run scene.toml KEY=VALUE...: the run is the file's scene with those keys set,
    its dataset's scene and history say so, and a bad key or value is refused naming it,
    with nothing written."""
    path = _write(tmp_path, GOOD)
    out = tmp_path / "o.nc"
    res = _invoke(["run", path, "mu_d=0.35", "profile.kind=random_walk", "run.t_end=2",
                   "-o", out, "-q"])
    assert res.exit_code == 0, res.output
    direct = dvf.simulate({**tomllib.loads(GOOD), "mu_d": 0.35,
                           "profile": {**tomllib.loads(GOOD)["profile"], "kind": "random_walk"},
                           "run": {**tomllib.loads(GOOD)["run"], "t_end": 2}})
    with xr.open_dataset(out) as ds:
        assert json.loads(ds.attrs["scene"])["mu_d"] == 0.35
        assert "mu_d=0.35 profile.kind=random_walk run.t_end=2" in ds.attrs["history"]
        np.testing.assert_array_equal(ds.velocity.values, direct.velocity.values)
    for words, key in ((["mu_dd=0.35"], "mu_dd"), (["layers.x=3"], "layers.x"),
                       (["=3"], "=3"), (["mu_d=0.7"], "mu_d"), (["profile.kind=whte"],
                                                                 "profile.kind")):
        bad = tmp_path / "bad.nc"
        res = _invoke(["run", path, *words, "-o", bad])
        assert res.exit_code == 2 and f"dvf: error: {key}" in res.output, (words, res.output)
        assert not bad.exists()


def test_an_override_given_twice_is_refused_and_a_list_may_hold_bare_words(tmp_path):
    """A key set twice on the command line, however spelled, is refused naming it (a
    sweep's stored text could not hold both, and which was meant is a guess); a list of
    bare words is a list of strings, as a bare word is a string, and is stored as TOML."""
    from dvf import overrides

    path = _write(tmp_path, GOOD)
    for words, key in ((["mu_d=0.3", "mu_d=0.35"], "mu_d"),
                       (["profile.kind=white", '"profile".kind=fbm'], '"profile".kind')):
        bad = tmp_path / "bad.nc"
        res = _invoke(["run", path, *words, "-o", bad])
        assert res.exit_code == 2 and f"dvf: error: {key}: set twice" in res.output, res.output
        assert not bad.exists()
    with pytest.raises(dvf.InputError, match="set twice"):
        overrides.parse(['grid.profile.kind=[white]', 'grid."profile.kind"=[fbm]'])
    with pytest.raises(dvf.InputError, match=r"set twice on the command line \(3 and 3\)"):
        overrides.parse(["layers=3", "layers=3"])  # the same value twice too
    (key, value, text), = overrides.parse(["grid.profile.kind=[white, random_walk,0.5]"])
    assert value == ["white", "random_walk", 0.5]
    assert tomllib.loads(f"v = {text}")["v"] == value
    assert overrides.parse(["k=[1,2]"])[0][1] == [1, 2]
    assert overrides.parse(["k=[a,]"])[0][1] == "[a,]"  # not a list: left to validation


def test_a_bad_option_or_a_missing_argument_is_one_line_and_exit_2(tmp_path):
    """Click's own refusals (an option's value out of its range, a missing argument, an
    unknown option) read as dvf's: one line on stderr naming what is wrong, exit 2 and
    nothing written; the console script's path, run as a user would. No command at all
    still shows the help."""
    from pathlib import Path

    script = Path(sys.executable).with_name("dvf")  # installed beside this interpreter
    if not script.exists():
        pytest.skip("the dvf console script is not installed beside this Python")
    for args, line in ((["fit", "x.nc", "--resamples", "5"],
                        "dvf: error: --resamples: 5 is not in the range x>=100."),
                       (["fit"], "dvf: error: Missing argument 'DATASET'. (dvf fit -h for "
                                 "help)"),
                       (["fit", "x.nc", "--bogus"], "dvf: error: No such option '--bogus'. "
                                                    "(dvf fit -h for help)")):
        res = subprocess.run([script, *args], cwd=tmp_path, capture_output=True, text=True)
        assert res.returncode == 2 and res.stderr == line + "\n" and res.stdout == "", res
    bare = subprocess.run([script], cwd=tmp_path, capture_output=True, text=True)
    assert bare.stdout.startswith("Usage: dvf") or bare.stderr.startswith("Usage: dvf"), bare
    assert "dvf: error" not in bare.stdout + bare.stderr  # no command: the help, not an error
    assert list(tmp_path.iterdir()) == []
