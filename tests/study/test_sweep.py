"""``dvf sweep`` / ``dvf status``: grid, seeds, parts, resume, refusal of bad sweeps."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner
from dask.distributed import Client

import dvf
from dvf import profiles, store
from dvf.study import sweep as sweep_mod
from dvf.cli import main
from dvf.solvers import event
from helpers import assert_cf

SWEEP = """\
[sweep]
name = "tiny"
members = 6
seed = 3
members_per_task = 4

[base]
layers = 40
width = 0.01
density = 1.0
pressure = 1.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 3.0
hurst = 0.4
[base.run]
t_end = 10.0
samples = 11
spacing = "log"

[grid]
layers = [40, 80]
"profile.kind" = ["white", "fbm"]
"""


def _sweep(tmp_path, text=SWEEP, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return sweep_mod.load_sweep(path)


def test_sweep_equals_direct_runs_member_by_member(tmp_path, client):
    sw = _sweep(tmp_path)
    calls = []
    out, failures = sweep_mod.run(sw, tmp_path / "out.nc", client=client, history="test",
                                  progress=lambda *a: calls.append(a))
    assert not failures
    # progress: runs done of 24, and the share of the work, each run weighed by its
    # point's layers (a 80-layer run counts twice a 40-layer one)
    assert calls[0] == (0, 24, 0.0) and calls[-1] == (24, 24, 1.0)
    shares = [c[2] for c in calls]
    assert shares == sorted(shares)
    steps = {round(b[2] - a[2], 12) for a, b in zip(calls, calls[1:])}
    assert steps == {round(4 * 40 / (12 * 40 + 12 * 80), 12), round(4 * 80 / 1440, 12),
                     round(2 * 40 / 1440, 12), round(2 * 80 / 1440, 12)}
    with xr.open_dataset(out) as ds:
        ds.load()
    assert ds.sizes == {"layers": 2, "profile_kind": 2, "member": 6, "t": 11}
    assert ds.member.attrs["standard_name"] == "realization"
    # grid dimensions are identifiers, with the scene key kept beside them
    assert sw.dims == ["layers", "profile_kind"]
    assert ds.profile_kind.attrs["dvf_key"] == "profile.kind"
    assert ds.profile_kind.attrs["long_name"] == "profile.kind"  # a string: no units
    assert (ds.layers.attrs["long_name"], ds.layers.attrs["units"]) == ("layer count", "1")
    assert ds.sel(profile_kind="white", layers=80).cluster_count.dims == ("member", "t")
    assert_cf(out)
    with xr.open_dataset(out) as again:  # and so from the file, with xarray alone
        for dim in again.dims:
            assert dim not in again.sel({dim: again[dim].values[0]}).dims, dim
    for p, point in enumerate(sw.points()):
        sc = sw.scene(p)
        seeds = profiles.member_seeds(3, 6, point=p)
        v0 = profiles.generate(sc.profile, sc.layers, sc.width, seeds)
        ref = event.solve(sc, v0, velocity=False, events=False)
        sel = dict(zip(sw.dims, point))
        np.testing.assert_array_equal(ds.convergence_time.sel(sel).values, ref.convergence_time)
        np.testing.assert_array_equal(ds.cluster_count.sel(sel).values, ref.observables["cluster_count"])
        # the point's inputs travel with the data: its scene as run and its seed index
        assert ds.scene.sel(sel).item() == sc.to_json()
        assert ds.point.sel(sel).item() == p
    assert ds.attrs["sweep_sha256"] == sw.digest and ds.attrs["seed"] == 3


def test_member_seeds_are_the_documented_scheme():
    """Member k of grid point p: SeedSequence(seed, spawn_key=(p, k)); of a scene: (k,)."""
    for got, key in zip(profiles.member_seeds(3, 4, first=2, point=5), [(5, k) for k in range(2, 6)]):
        assert got.spawn_key == key and got.entropy == 3
    assert [s.spawn_key for s in profiles.member_seeds(3, 2)] == [(0,), (1,)]


def test_fit_and_report_read_the_dataset_alone(tmp_path, client, monkeypatch):
    """Fits and reports take each point's scene from the dataset: they never parse the
    sweep into a Sweep again, and they give what the fit gave before this was so."""
    from dvf.study import fit, report

    sw = _sweep(tmp_path)
    out, failures = sweep_mod.run(sw, tmp_path / "out.nc", client=client, history="test")
    assert not failures
    with xr.open_dataset(out) as ds:
        ds.load()
    expected = fit.fit_dataset(ds)

    def no_sweep(*args, **kwargs):
        raise AssertionError("a Sweep was built again from the sweep text")

    monkeypatch.setattr(sweep_mod.Sweep, "__init__", no_sweep)
    again = fit.fit_dataset(ds)
    for made in (expected, again):  # the history lines differ in their timestamps
        assert made.attrs.pop("history").startswith("test\n")
    xr.testing.assert_identical(expected, again)
    # the fits file: CF, integer counts and flags, the variables this sweep cannot have
    # (no prefactor or onset: no parabola, no incline) left out and said why
    again.attrs["history"] = "test"
    store.write_netcdf(again, tmp_path / "fits.nc")
    assert_cf(tmp_path / "fits.nc")
    with xr.open_dataset(tmp_path / "fits.nc") as f:
        assert "prefactor" not in f and "onset_layers" not in f
        assert re.search(r"(^|; )prefactor, [^;]*: no grid point is a parabola",
                         f.attrs["omitted_variables"])
        assert f.members_used.dtype.kind == "i" and f.window_points.dtype.kind == "i"
        assert f.beta.sel(profile_kind="fbm", layers=40).size == 1
    assert not [n for n, v in again.data_vars.items()
                if v.dtype.kind == "f" and not np.isfinite(v.values).any()]
    assert report.write_report(ds, again, tmp_path / "rep", echo=lambda s: None).is_file()
    with pytest.raises(dvf.InputError, match="older dvf"):
        fit.fit_dataset(ds.drop_vars(["scene", "point"]))


def test_velocity_histories_kept_when_asked_and_padded_where_layers_differ(tmp_path, client):
    sw = _sweep(tmp_path, SWEEP + "\n[output]\nvelocity = true\n")
    out, failures = sweep_mod.run(sw, tmp_path / "v.nc", client=client, history="test")
    assert not failures
    with xr.open_dataset(out) as ds:
        ds.load()
    assert ds.velocity.dims == ("layers", "profile_kind", "member", "t", "layer")
    assert_cf(out)
    assert ds.sizes["layer"] == 80 and ds.velocity.attrs["units"] == "m s-1"
    for p, point in enumerate(sw.points()):
        sc = sw.scene(p)
        seeds = profiles.member_seeds(3, 6, point=p)
        v0 = profiles.generate(sc.profile, sc.layers, sc.width, seeds)
        ref = event.solve(sc, v0, velocity=True, events=False)
        got = ds.velocity.sel(dict(zip(sw.dims, point))).values
        np.testing.assert_array_equal(got[:, :, : sc.layers], ref.velocity)
        assert np.isnan(got[:, :, sc.layers:]).all()
    # resumed with half its tasks from the journal: velocity histories read back from
    # the records written before are the same, bit for bit
    book = sweep_mod.journal_of(sweep_mod.parts_dir(out))
    records = book.scan()[0]
    keep = records[len(records) // 2].start
    book.path.write_bytes(book.path.read_bytes()[:keep])
    assert 0 < sweep_mod.status(out)["done"] < len(sw.tasks())
    sweep_mod.run(sw, out, client=client, history="test")
    with xr.open_dataset(out) as again:
        xr.testing.assert_identical(again.load().drop_vars("wall_time"),
                                    ds.drop_vars("wall_time"))
    # without the key there is no velocity variable
    with xr.open_dataset(sweep_mod.run(_sweep(tmp_path, SWEEP, "n.toml"), tmp_path / "n.nc",
                                       client=client, history="t")[0]) as ds:
        assert "velocity" not in ds


def test_small_tasks_go_to_dask_in_groups_that_cover_the_plan(tmp_path):
    """Every task once, in plan order; at most GROUP_MAX tasks or GROUP_RUNS layer-runs a
    group (a task larger than that alone), and four groups a worker where tasks allow."""
    sw = _sweep(tmp_path, SWEEP.replace("members_per_task = 4", "members_per_task = 1"))
    tasks = sw.tasks()
    for workers in (1, 2, 3):
        groups = sweep_mod.groups(sw, tasks, workers)
        assert [t for g in groups for t in g] == tasks
        assert len(groups) >= min(len(tasks), 4 * workers)
        assert all(len(g) <= sweep_mod.GROUP_MAX for g in groups)
    big = sweep_mod.groups(sw, tasks, 1)
    assert max(len(g) for g in big) == -(-len(tasks) // 4)  # 24 tasks of 40 or 80 runs
    sw.layers = [sweep_mod.GROUP_RUNS] * len(sw.layers)  # as if each task filled a group
    assert all(len(g) == 1 for g in sweep_mod.groups(sw, tasks, 1))


def test_chunking_does_not_change_results(tmp_path, client):
    a = _sweep(tmp_path, SWEEP, "a.toml")
    b = _sweep(tmp_path, SWEEP.replace("members_per_task = 4", "members_per_task = 1"), "b.toml")
    out_a, _ = sweep_mod.run(a, tmp_path / "a.nc", client=client, history="t")
    out_b, _ = sweep_mod.run(b, tmp_path / "b.nc", client=client, history="t")
    with xr.open_dataset(out_a) as da, xr.open_dataset(out_b) as db:
        for name in ("convergence_time", "cluster_count", "extremal_plug_width"):
            xr.testing.assert_identical(da[name], db[name])


def _records(out):
    """The good records of the journal of sweep output ``out``, in file order."""
    return sweep_mod.journal_of(sweep_mod.parts_dir(out)).scan()[0]


def test_resume_recomputes_only_missing_or_broken_tasks(tmp_path, client):
    """A record cut out of the journal and one with a flipped byte: the rerun runs those
    two tasks again and no other (the others' wall-clock times are the first run's), and
    leaves a journal of good records alone."""
    sw = _sweep(tmp_path)
    out = tmp_path / "out.nc"
    sweep_mod.run(sw, out, client=client, history="t")
    with xr.open_dataset(out) as ds:
        first = ds.load()
    book = sweep_mod.journal_of(sweep_mod.parts_dir(out))
    records = _records(out)
    tasks = sw.tasks()
    assert sorted(r.task for r in records) == sorted(tasks) and len(records) == len(tasks)
    gone, broken = records[1], records[2]
    data = bytearray(book.path.read_bytes())
    data[broken.end - 3] ^= 0x01  # in the payload: the record's CRC-32 no longer matches
    book.path.write_bytes(bytes(data[:gone.start] + data[gone.end:]))
    st = sweep_mod.status(out)
    assert (st["done"], st["pending"], st["failed"], st["bad"]) == (len(tasks) - 2, 2, 0, 1)
    sweep_mod.run(sw, out, client=client, history="t")
    after = _records(out)
    assert sorted(r.task for r in after) == sorted(tasks)
    assert {r.task for r in after[-2:]} == {gone.task, broken.task}  # the two, appended
    assert sweep_mod.status(out)["bad"] == 0
    with xr.open_dataset(out) as ds:
        again = ds.load()
    xr.testing.assert_identical(again.drop_vars("wall_time"), first.drop_vars("wall_time"))
    rerun = {gone.task, broken.task}
    for p, first_member, count in (t for t in tasks if t not in rerun):
        at = dict(zip(sw.dims, sw.points()[p]), member=slice(first_member,
                                                              first_member + count - 1))
        xr.testing.assert_identical(again.wall_time.sel(at), first.wall_time.sel(at))


def test_changed_sweep_refused_without_restart(tmp_path, client):
    sw = _sweep(tmp_path)
    out = tmp_path / "out.nc"
    sweep_mod.run(sw, out, client=client, history="t")
    other = _sweep(tmp_path, SWEEP.replace("seed = 3", "seed = 4"), "other.toml")
    with pytest.raises(sweep_mod.InputError):
        sweep_mod.prepare(other, out)
    sweep_mod.prepare(other, out, restart=True)


def test_parts_of_other_code_refused_without_restart(tmp_path, client):
    """Resuming with changed dvf source would mix two computations in one output: refused
    (naming the output and --restart) unless --restart, which recomputes everything."""
    sw = _sweep(tmp_path)
    out = tmp_path / "out.nc"
    sweep_mod.run(sw, out, client=client, history="t")
    manifest = sweep_mod.parts_dir(out) / "sweep.json"
    meta = json.loads(manifest.read_text())
    assert meta["code"] == store.code_digest()
    with xr.open_dataset(out) as ds:
        assert ds.attrs["dvf_code_sha256"] == store.code_digest()
    meta["code"] = "0" * 64  # as if an older build had written the parts
    manifest.write_text(json.dumps(meta))
    with pytest.raises(sweep_mod.InputError, match="other dvf code.*--restart"):
        sweep_mod.prepare(sw, out)
    folder = sweep_mod.prepare(sw, out, restart=True)
    assert not list(folder.glob("*.nc")) and not sweep_mod.journal_of(folder).path.exists()
    assert json.loads(manifest.read_text())["code"] == store.code_digest()


BAD = [
    ("members = 6", "members = 0", "sweep.members"),
    ("members = 6", 'members = "six"', "sweep.members"),
    ('name = "tiny"', 'name = "tiny"\ncolour = 1', "sweep.colour"),
    ("layers = [40, 80]", "layers = []", "grid.layers"),
    ("layers = [40, 80]", "layers = [40, 0]", "grid.layers"),
    ('"profile.kind" = ["white", "fbm"]', '"profile.knd" = ["white", "fbm"]',
     "grid.profile.knd"),
    ("hurst = 0.4", "hurst = 0.4\nspin = 2", "base.profile.spin"),
    ('"profile.kind" = ["white", "fbm"]', '"profile.kind" = ["white"]', "base.profile.hurst"),
    ("[grid]", "[output]\nobservables = [\"speed\"]\n[grid]", "output.observables"),
    ("[grid]", "[output]\nvelocity = 1\n[grid]", "output.velocity"),
    ('name = "tiny"', "name = { a = 1 }", "sweep.name"),
    ('name = "tiny"', "name = [1, 2]", "sweep.name"),
    ("members = 6", "members = 1000000000000000000000000000000", "sweep.members"),
    ("members = 6", "members = 1000000000000", "sweep.members"),
    ("members = 6", "members = 300000000", "sweep.members"),  # the counts: 50 GiB
    ("members_per_task = 4", "members_per_task = 100000000000000000000", "sweep.members_per_task"),
    ('"profile.kind" = ["white", "fbm"]', '"profile.kind" = ["white", "fbm"]\n'
     + "\n".join(f"{k} = {list(range(1, 101))}" for k in ("width", "density", "pressure")),
     "grid"),
]


@pytest.mark.parametrize("old,new,key", BAD, ids=[b[2] + ":" + b[1][:12] for b in BAD])
def test_bad_sweep_exits_2_and_writes_nothing(tmp_path, old, new, key):
    assert old in SWEEP
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.replace(old, new, 1))
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(tmp_path / "out.nc")])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_cli_sweep_on_a_process_cluster_and_status(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out.nc"
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(out), "--workers", "2"])
    assert res.exit_code == 0, res.output
    assert out.exists()
    res = CliRunner().invoke(main, ["status", str(out)])
    assert res.exit_code == 0 and "done 8" in res.output


def _drop_wall(ds):
    return ds.drop_vars("wall_time")


def _reference(tmp_path, text, client):
    sw = _sweep(tmp_path, text, "ref.toml")
    out, _ = sweep_mod.run(sw, tmp_path / "ref.nc", client=client, history="t")
    with xr.open_dataset(out) as ds:
        return _drop_wall(ds.load())


def _tls_files(tmp_path):
    """A self-signed key and certificate (dask's own ``Security.temporary``) as PEM files."""
    from distributed.security import Security

    sec = Security.temporary()
    key, cert = tmp_path / "key.pem", tmp_path / "cert.pem"
    key.write_text(sec.tls_client_key)
    cert.write_text(sec.tls_client_cert)
    return key, cert


@pytest.mark.parametrize("protocol", ["tcp", "tls"])
def test_scheduler_and_two_workers_as_separate_processes(tmp_path, client, protocol):
    import contextlib
    import subprocess
    import sys
    import time

    import dask

    bindir = Path(sys.executable).parent
    dask_cmd = str(bindir / "dask") if (bindir / "dask").exists() else "dask"
    tls_args, config = [], {}
    if protocol == "tls":  # the scheduler, workers and dvf all prove themselves with one cert
        key, cert = _tls_files(tmp_path)
        tls_args = ["--tls-ca-file", str(cert), "--tls-cert", str(cert), "--tls-key", str(key)]
        config = {"distributed.comm.tls.ca-file": str(cert),
                  "distributed.comm.tls.client.cert": str(cert),
                  "distributed.comm.tls.client.key": str(key),
                  "distributed.comm.require-encryption": True}
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask_cmd, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--protocol", protocol, *tls_args, "--no-dashboard",
                               "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out.nc"
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size > 0:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith(protocol + "://")
        for _ in range(2):
            procs.append(subprocess.Popen(
                [dask_cmd, "worker", address, "--nthreads", "1", *tls_args, "--no-dashboard"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        if protocol == "tls":  # without the certificate the scheduler cannot be reached
            res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(out),
                                            "--scheduler", address])
            assert res.exit_code == 2, res.output
            assert "--scheduler" in res.output and not out.exists()
        with dask.config.set(config) if config else contextlib.nullcontext():
            with Client(address) as remote:
                remote.wait_for_workers(2, timeout=60)
            res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(out),
                                            "--scheduler", address])
        assert res.exit_code == 0, res.output
        assert "not encrypted" not in res.output
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    with xr.open_dataset(out) as ds:
        # same bits (assert_equal compares values exactly; attributes hold the command)
        xr.testing.assert_equal(_drop_wall(ds.load()), _reference(tmp_path, SWEEP, client))


KILL_SWEEP = SWEEP.replace("members = 6", "members = 12").replace(
    "members_per_task = 4", "members_per_task = 1")


@pytest.mark.parametrize("kill_after", [1, 20])
def test_sigkill_then_resume_is_bit_identical(tmp_path, client, kill_after):
    import os
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "s.toml"
    path.write_text(KILL_SWEEP)
    out = tmp_path / "out.nc"
    cmd = [sys.executable, "-m", "dvf.cli", "sweep", str(path), "-o", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    folder = sweep_mod.parts_dir(out)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if folder.exists() and len(_records(out)) >= kill_after:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_tasks = 4 * 12
    st = sweep_mod.status(out)
    done, pending, failed = st["done"], st["pending"], st["failed"]
    assert done + pending + failed == n_tasks and done >= kill_after
    assert not out.exists() or done == n_tasks
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    with xr.open_dataset(out) as ds:
        got = _drop_wall(ds.load())
    xr.testing.assert_equal(got, _reference(tmp_path, KILL_SWEEP, client))
    assert sorted(got.member.values) == list(range(12))


@pytest.mark.parametrize("grouped", [False, True], ids=["as planned", "one group"])
def test_failing_task_is_reported_and_the_rest_finishes(tmp_path, client, monkeypatch,
                                                         grouped):
    """Also when every task travels in one dask task: a failure is its task's alone."""
    if grouped:
        monkeypatch.setattr(sweep_mod, "groups", lambda sweep, tasks, workers: [tasks])
    text = SWEEP.replace("samples = 11", "samples = 11\nmax_events = 2000").replace(
        "layers = [40, 80]", "layers = [40, 4000]").replace("t_end = 10.0", "t_end = 1000.0")
    sw = _sweep(tmp_path, text)
    out = tmp_path / "out.nc"
    path, failures = sweep_mod.run(sw, out, client=client, history="t")
    assert path is None and failures
    assert all(point["layers"] == 4000 for point, _, _ in failures)
    assert all("max_events" in err for _, _, err in failures)
    st = sweep_mod.status(out)
    done, pending, failed = st["done"], st["pending"], st["failed"]
    assert failed == len(failures) and done == len(sw.tasks()) - failed and pending == 0
    assert not out.exists()


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[2] / "sweeps").glob("*.toml")),
                         ids=lambda p: p.name)
def test_shipped_sweep_files_are_valid(path):
    sw = sweep_mod.load_sweep(path)
    assert sw.tasks()


def test_readme_sweep_example_is_valid(tmp_path):
    text = (Path(__file__).parents[2] / "README.md").read_text()
    block = text.split("## Sweeps", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "readme.toml"
    path.write_text(block)
    sw = sweep_mod.load_sweep(path)
    assert sw.keys == ["layers", "profile.kind"] and sw.members == 200


def test_resume_guard_covers_result_code_only():
    """Editing a report, a fit, a benchmark or the CLI does not refuse a running sweep's
    resume; editing the model, the solvers or the sweep's task code does."""
    root = Path(store.__file__).parent
    names = {str(p.relative_to(root)) for p in store.result_code_files()}
    for kept in ("scene.py", "profiles.py", "observables.py", "store.py", "api.py",
                 "study/sweep.py", "study/spec.py", "study/combine.py", "jit.py",
                 "solvers/event/_kernel.py", "solvers/stepping/_tv.py"):
        assert kept in names, kept
    assert not any(n.startswith(("bench/", "check/", "study/fit", "study/report",
                                 "study/theory", "study/plan", "study/windows", "study/demo",
                                 "cli")) for n in names), names


def test_parts_are_removed_after_the_combine_unless_kept_and_a_rerun_does_nothing(tmp_path):
    import os

    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out.nc"
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert out.is_file() and not sweep_mod.parts_dir(out).exists()
    stamp = os.stat(out).st_mtime_ns
    again = CliRunner().invoke(main, ["sweep", str(path), "-o", str(out), "--workers", "1"])
    assert again.exit_code == 0 and "nothing to run" in again.stderr, again.output
    assert os.stat(out).st_mtime_ns == stamp  # not recomputed, not rewritten
    st = CliRunner().invoke(main, ["status", str(out)])
    n = len(sweep_mod.load_sweep(path).tasks())
    assert st.exit_code == 0 and f"done {n} " in st.output and "combined" in st.output, st.output
    kept = tmp_path / "kept.nc"
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(kept), "--workers", "1",
                                    "--keep-parts"])
    assert res.exit_code == 0 and len(_records(kept)) == n
    # one journal holds every task: the files a sweep leaves do not grow with its tasks
    assert sorted(p.name for p in sweep_mod.parts_dir(kept).iterdir()) == ["journal.dvfj",
                                                                          "sweep.json"]
    with xr.open_dataset(out) as a, xr.open_dataset(kept) as b:
        xr.testing.assert_equal(_drop_wall(a.load()), _drop_wall(b.load()))


def test_key_value_overrides_are_kept_in_the_sweep_text_and_mean_another_sweep(tmp_path):
    """dvf sweep s.toml KEY=VALUE...: the keys are set as the file would set them
    (grid.profile.kind means the grid key "profile.kind"), kept in the dataset's sweep
    text, so that a rerun with the same ones is this sweep (nothing to run) and one with
    others is refused for this output."""
    from click.testing import CliRunner

    from dvf.cli import main

    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "o.nc"
    words = ["sweep", str(path), "grid.layers=[20, 30]", "sweep.members=2",
             'grid.profile.kind=["fbm"]', "-o", str(out), "-q", "--workers", "1"]
    res = CliRunner().invoke(main, words)
    assert res.exit_code == 0, res.output
    with xr.open_dataset(out) as ds:
        assert ds["layers"].values.tolist() == [20, 30] and ds.sizes["member"] == 2
        assert ds["profile_kind"].values.tolist() == ["fbm"]
        assert ds.attrs["sweep"].startswith(SWEEP.rstrip("\n"))
        assert '"grid.layers" = [20, 30]' in ds.attrs["sweep"]
        assert "sweep.members=2" in ds.attrs["history"]
        assert sweep_mod.Sweep(sweep_mod.read_toml_text(ds.attrs["sweep"]),
                               ds.attrs["sweep"]).members == 2
    again = CliRunner().invoke(main, [w for w in words if w != "-q"])
    assert again.exit_code == 0 and "nothing to run" in again.output
    other = CliRunner().invoke(main, [w.replace("members=2", "members=3") for w in words])
    assert other.exit_code == 2 and "not this sweep's output" in other.output
    bad = CliRunner().invoke(main, words[:2] + ["grid.layer=[20]", "-o", str(tmp_path / "b.nc")])
    assert bad.exit_code == 2 and "grid.layer" in bad.output


def test_run_keys_that_keep_the_time_axis_can_be_swept(tmp_path):
    """A grid may sweep run.dt (or run.solver, ...): the output times stay shared; the
    keys that make them are refused with the reason."""
    text = SWEEP.replace('[grid]\nlayers = [40, 80]\n"profile.kind" = ["white", "fbm"]\n',
                         '[grid]\n"run.dt" = [0.01, 0.001]\n').replace(
        '[base.run]\n', '[base.run]\nsolver = "stepping"\n').replace("hurst = 0.4\n", "")
    sw = _sweep(tmp_path, text)
    assert [sw.scene(p).solver_options["dt"] for p in range(2)] == [0.01, 0.001]
    assert sw.solvers == ["stepping"]
    text = SWEEP.replace('[grid]\n', '[grid]\n"run.solver" = ["event", "regularized"]\n')
    both = _sweep(tmp_path, text.replace("mu_s = 0.5", "mu_s = 0.3"), name="both.toml")
    assert both.solvers == ["event", "regularized"]
    from dvf.study.combine import grid_attrs

    assert grid_attrs("run.dt")["units"] == "s"
    for key in ("run.t_end", "run.samples", "run.times"):
        bad = SWEEP.replace('[grid]\n', f'[grid]\n"{key}" = [1, 2]\n')
        with pytest.raises(dvf.InputError, match="output times are shared") as err:
            _sweep(tmp_path, bad, name="bad.toml")
        assert err.value.key == f"grid.{key}"


ZIP = SWEEP.replace('[grid]\nlayers = [40, 80]\n"profile.kind" = ["white", "fbm"]\n',
                    '[grid]\n"profile.kind" = ["white", "fbm"]\n\n[zip]\nlayers = [40, 80, 160]\n'
                    'pressure = [1.0, 2.0, 4.0]\n')


def test_zip_pairs_values_along_one_axis(tmp_path):
    """[zip]: lists of one length swept together: one axis (the first key's), the others
    its coordinates; every point's scene has the pair; the dataset passes CF."""
    sw = _sweep(tmp_path, ZIP)
    assert sw.keys == ["profile.kind", "layers"] and sw.n_points == 6
    pairs = {(sw.scene(p).layers, float(sw.scene(p).pressure[0])) for p in range(sw.n_points)}
    assert pairs == {(40, 1.0), (80, 2.0), (160, 4.0)}
    out = tmp_path / "z.nc"
    _, ds = sweep_mod.run_file(tmp_path / "s.toml", out, workers=1, keep_parts=False)
    assert ds["pressure"].dims == ("layers",) and ds["pressure"].values.tolist() == [1, 2, 4]
    assert ds["pressure"].attrs["units"] == "Pa" and ds["pressure"].attrs["dvf_key"] == "pressure"
    assert_cf(out)
    from dvf.study import fit

    fits = fit.fit_dataset(ds)
    assert fits["pressure"].values.tolist() == [1, 2, 4]
    from dvf.study.report import tables

    head, *rows = tables.format_table(fits).splitlines()[:7]
    assert head.split()[:3] == ["profile_kind", "layers", "pressure"]  # the partner shown
    assert {tuple(r.split()[1:3]) for r in rows} == {("40", "1.0"), ("80", "2.0"), ("160", "4.0")}
    assert "| layers | pressure |" in tables.markdown_table(fits, 95)
    for text, key, problem in (
            (ZIP.replace("pressure = [1.0, 2.0, 4.0]", "pressure = [1.0, 2.0]"), "zip.pressure",
             "one to one"),
            (ZIP.replace("pressure = [1.0, 2.0, 4.0]", '"profile.kind" = ["a", "b", "c"]'),
             "zip.profile.kind", r"in \[grid\] too"),
            (ZIP.replace("layers = [40, 80, 160]", "layers = [40, 40, 160]"), "zip.layers",
             "repeated"),
            (ZIP.replace("pressure = [1.0, 2.0, 4.0]", "pressure = [1.0, -2.0, 4.0]"),
             "zip.pressure", "at grid point")):
        with pytest.raises(dvf.InputError, match=problem) as err:
            _sweep(tmp_path, text, name="bad.toml")
        assert err.value.key == key, (key, err.value)
