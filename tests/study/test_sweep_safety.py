"""Sweeps that cannot lose or mix data: one writer, verified parts, inputs never overwritten.

Each test reproduces one of the defects found by trying dvf as a hostile user would,
and shows it refused or repaired.
"""

import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from dvf import store
from dvf.cli import main
from dvf.study import plan as plan_mod, sweep as sweep_mod

from test_sweep import SWEEP

SCENE = """\
layers = 20
width = 0.01
density = 1.0
pressure = 1.0
mu_d = 0.3
mu_s = 0.5
[profile]
kind = "white"
mean = 3.0
[run]
t_end = 1.0
samples = 3
"""


def _cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _files(folder):
    return sorted(p.name for p in Path(folder).iterdir())


# -- outputs never overwrite inputs or special files ------------------------------------

def test_run_output_that_is_its_input_is_refused(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    res = _cli("run", scene, "-o", scene)
    assert res.exit_code == 2 and "-o" in res.stderr and "input" in res.stderr
    assert scene.read_text() == SCENE


def test_sweep_output_that_is_its_input_is_refused(tmp_path):
    path = tmp_path / "w.toml"
    path.write_text(SWEEP)
    res = _cli("sweep", path, "-o", path)
    assert res.exit_code == 2 and "input" in res.stderr
    assert path.read_text() == SWEEP and _files(tmp_path) == ["w.toml"]


def test_fit_output_that_is_its_dataset_is_refused(tmp_path):
    data = tmp_path / "x.nc"
    data.write_bytes(b"not replaced")
    res = _cli("fit", data, "-o", data)
    assert res.exit_code == 2 and "input" in res.stderr
    assert data.read_bytes() == b"not replaced"


@pytest.mark.parametrize("special", ["fifo", "symlink", "separator", "directory"])
def test_special_outputs_are_refused_and_left_alone(tmp_path, special):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    target = tmp_path / "target.nc"
    target.write_bytes(b"keep")
    out = tmp_path / "out.nc"
    if special == "fifo":
        os.mkfifo(out)
    elif special == "symlink":
        out.symlink_to(target)
    elif special == "directory":
        out.mkdir()
    arg = str(tmp_path / "newname") + "/" if special == "separator" else str(out)
    res = _cli("run", scene, "-o", arg)
    assert res.exit_code == 2, res.output
    assert len(res.stderr.strip().splitlines()) == 1 and "-o" in res.stderr
    assert target.read_bytes() == b"keep"
    if special == "fifo":
        assert out.exists() and not out.is_file()
    if special == "separator":
        assert not (tmp_path / "newname").exists()


# -- one writer per output ---------------------------------------------------------------

def _lock_of(path, pid, host=None):
    lock = Path(str(path) + ".lock")
    lock.write_text(json.dumps({"host": host or socket.gethostname(), "pid": pid,
                                "started": "2026-12-16T00:00:00+00:00"}))
    return lock


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out.nc"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock = _lock_of(out, holder.pid)
        res = _cli("sweep", path, "-o", out, "--workers", "1")
        assert res.exit_code == 2, res.output
        assert f"pid {holder.pid}" in res.stderr and "one writer" in res.stderr
        assert _files(tmp_path) == ["out.nc.lock", "s.toml"]  # nothing written
        assert lock.exists()  # and the holder's lock is left alone
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_lock_is_taken_over(tmp_path, client):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    out = tmp_path / "out.nc"
    lock = _lock_of(out, gone.pid)
    messages = []
    with store.OutputLock(out, echo=messages.append) as held:
        assert json.loads(lock.read_text())["pid"] == os.getpid() and held.held
    assert "stale lock" in messages[0] and not lock.exists()


def _race(lock_out, barrier, holding, most, won):
    """One of the racing processes: take the lock, count the holders while holding it."""
    barrier.wait()
    try:
        lock = store.OutputLock(lock_out).acquire()
    except store.InputError:
        return
    with holding.get_lock():
        holding.value += 1
        most.value = max(most.value, holding.value)
    won.value += 1
    time.sleep(0.02)
    with holding.get_lock():
        holding.value -= 1
    lock.release()


def test_eight_processes_racing_for_a_stale_lock_never_both_hold_it(tmp_path):
    """100 rounds of 8 processes started together on one stale lock (a dead pid's): at
    every moment at most one holds it, and some process gets it."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    out = tmp_path / "out.nc"
    for _ in range(100):
        _lock_of(out, gone.pid)
        barrier = ctx.Barrier(8)
        holding, most, won = ctx.Value("i", 0), ctx.Value("i", 0), ctx.Value("i", 0, lock=True)
        procs = [ctx.Process(target=_race, args=(out, barrier, holding, most, won))
                 for _ in range(8)]
        for proc in procs:
            proc.start()
        for proc in procs:
            proc.join(30)
            assert proc.exitcode == 0
        assert most.value == 1 and won.value >= 1, (most.value, won.value)
        assert not Path(str(out) + ".lock").exists()  # the last holder removed it


@pytest.mark.parametrize("content", [b"{not json", b"\x00\x01garbage", b'{"pid": "x"}',
                                     b"[1, 2]"])
def test_an_unreadable_lock_is_never_taken_over(tmp_path, content):
    out = tmp_path / "out.nc"
    lock = Path(str(out) + ".lock")
    lock.write_bytes(content)
    with pytest.raises(store.InputError, match="cannot read"):
        store.OutputLock(out).acquire()
    assert lock.read_bytes() == content


def test_a_lock_path_that_is_a_folder_is_refused(tmp_path):
    out = tmp_path / "out.nc"
    Path(str(out) + ".lock").mkdir()
    with pytest.raises(store.InputError, match="not a regular file"):
        store.OutputLock(out).acquire()


def test_a_lock_from_another_host_is_never_taken_over(tmp_path):
    out = tmp_path / "out.nc"
    _lock_of(out, 1, host="elsewhere.example")
    with pytest.raises(store.InputError, match="elsewhere.example"):
        store.OutputLock(out).acquire()


def test_two_sweeps_on_one_output_at_once_never_mix(tmp_path, client):
    """Started together: one refuses (the lock), or both finish with one sweep's data."""
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    other = tmp_path / "b.toml"
    other.write_text(SWEEP.replace("seed = 3", "seed = 4"))
    out = tmp_path / "out.nc"
    cmd = [sys.executable, "-m", "dvf.cli", "sweep"]
    a = subprocess.Popen(cmd + [str(path), "-o", str(out), "--workers", "1"],
                         stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    b = subprocess.Popen(cmd + [str(other), "-o", str(out), "--workers", "1", "--restart"],
                         stderr=subprocess.PIPE, text=True)
    (_, err_a), (_, err_b) = a.communicate(timeout=300), b.communicate(timeout=300)
    codes = sorted([a.returncode, b.returncode])
    assert codes in ([0, 0], [0, 2]), (err_a, err_b)
    if codes == [0, 2]:
        assert "one writer" in (err_a + err_b)
    with xr.open_dataset(out) as ds:
        ds.load()
    made_by = other if "seed = 4" in ds.attrs["sweep"] else path
    ref_out, _ = sweep_mod.run(sweep_mod.load_sweep(made_by), tmp_path / "ref.nc",
                               client=client, history="t")
    with xr.open_dataset(ref_out) as ref:
        xr.testing.assert_identical(ds.drop_vars("wall_time").assign_attrs(history=""),
                                    ref.load().drop_vars("wall_time").assign_attrs(history=""))
    assert not Path(str(out) + ".lock").exists()


# -- a verified journal ------------------------------------------------------------------

def _done_sweep(tmp_path, client):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.replace("members = 6", "members = 60").replace(
        "members_per_task = 4", "members_per_task = 30"))
    sw = sweep_mod.load_sweep(path)
    out = tmp_path / "out.nc"
    sweep_mod.run(sw, out, client=client, history="t")
    with xr.open_dataset(out) as ds:
        return sw, out, ds.load()


def _book(out):
    return sweep_mod.journal_of(sweep_mod.parts_dir(out))


def _task_data(sw, out):
    """Task -> its arrays, for every task the journal holds as done."""
    done, _, _ = sweep_mod.scan(sw, sweep_mod.parts_dir(out))
    return {task: _book(out).read(rec) for task, rec in done.items()}


def test_flipped_bytes_anywhere_in_the_journal_never_pass_as_good_data(tmp_path, client):
    """16 flipped bytes at 40 places across the journal: each copy either loses the
    tasks it touched (then recomputed), or reads back exactly the data written."""
    sw, out, first = _done_sweep(tmp_path, client)
    book = _book(out)
    good = book.path.read_bytes()
    original = _task_data(sw, out)
    refused = []
    for at in np.linspace(0, len(good) - 16, 40).astype(int):
        data = bytearray(good)
        data[at:at + 16] = bytes(b ^ 0xFF for b in data[at:at + 16])
        book.path.write_bytes(bytes(data))
        got = _task_data(sw, out)
        for task, arrays in got.items():
            assert arrays.keys() == original[task].keys()
            for name in arrays:
                np.testing.assert_array_equal(arrays[name], original[task][name])
        if len(got) < len(original):
            refused.append(bytes(data))
    assert len(refused) >= 30, len(refused)  # nearly every byte is data or its frame
    book.path.write_bytes(refused[len(refused) // 2])
    assert sweep_mod.status(out)["bad"] >= 1
    sweep_mod.run(sw, out, client=client, history="t")
    assert sweep_mod.status(out)["bad"] == 0 and len(_task_data(sw, out)) == len(sw.tasks())
    with xr.open_dataset(out) as ds:
        xr.testing.assert_identical(ds.load().drop_vars("wall_time"), first.drop_vars("wall_time"))


def test_records_of_another_sweep_or_task_are_refused_and_recomputed(tmp_path, client):
    """A journal copied from another sweep's folder (same code), and a well-formed
    record whose members are not those of its task: neither counts."""
    sw, out, first = _done_sweep(tmp_path, client)
    other = tmp_path / "b.toml"
    other.write_text(sw.text.replace("seed = 3", "seed = 4"))
    b_out = tmp_path / "b.nc"
    sweep_mod.run(sweep_mod.load_sweep(other), b_out, client=client, history="t")
    _book(out).path.write_bytes(_book(b_out).path.read_bytes())
    assert sweep_mod.status(out)["done"] == 0
    sweep_mod.run(sw, out, client=client, history="t")
    with xr.open_dataset(out) as ds:
        xr.testing.assert_identical(ds.load().drop_vars("wall_time"), first.drop_vars("wall_time"))
    tasks = sw.tasks()
    arrays = _task_data(sw, out)[tasks[1]]
    header = {"task": list(tasks[0]), "status": "done", "sweep_sha256": sw.digest,
              "dvf_code_sha256": store.code_digest()}
    with _book(out) as book:
        book.append(header, arrays)  # task 0's header, task 1's members
    records, bad = _book(out).scan(sweep_mod._acceptor(sw))
    assert bad == 1 and len(records) == len(tasks)


_RUN_TASKS = sweep_mod.run_tasks


def _other_build(text, tasks):
    """A worker with other dvf code: its results, and a code digest not ours."""
    return "0" * 64, _RUN_TASKS(text, tasks)[1]


def test_results_of_a_worker_with_other_code_are_refused(tmp_path, client, monkeypatch):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    sw = sweep_mod.load_sweep(path)
    out = tmp_path / "out.nc"
    monkeypatch.setattr(sweep_mod, "run_tasks", _other_build)
    got, failures = sweep_mod.run(sw, out, client=client, history="t")
    assert got is None and len(failures) == len(sw.tasks()) and not out.exists()
    assert all("other dvf code" in err and "0" * 12 in err for _, _, err in failures)
    st = sweep_mod.status(out)
    assert (st["done"], st["failed"]) == (0, len(sw.tasks()))
    monkeypatch.undo()
    got, failures = sweep_mod.run(sw, out, client=client, history="t")
    assert not failures and sweep_mod.status(out)["done"] == len(sw.tasks())


def test_a_kill_during_the_output_write_loses_nothing(tmp_path, client):
    """What a kill during the output's write (or the journal's repair) leaves: the whole
    journal, no output, half-written temporary files. The rerun removes those and writes
    the same data, running nothing."""
    sw, out, first = _done_sweep(tmp_path, client)
    folder = sweep_mod.parts_dir(out)
    out.unlink()
    left = [folder / "journal.dvfj.tmp", tmp_path / ".out.nc.xyz.part"]
    for path in left:
        path.write_bytes(b"half")
    book = _book(out)
    stamp, size = book.path.stat().st_mtime_ns, book.path.stat().st_size
    sweep_mod.run(sw, out, client=client, history="t")
    assert not any(p.exists() for p in left)
    assert (book.path.stat().st_mtime_ns, book.path.stat().st_size) == (stamp, size)
    with xr.open_dataset(out) as ds:
        xr.testing.assert_identical(ds.load(), first)


def test_a_torn_record_at_the_end_is_cut_off_and_its_task_rerun(tmp_path, client):
    """A kill while a record is being appended leaves its first bytes: that task is
    pending, and the writer cuts them off before it appends."""
    sw, out, first = _done_sweep(tmp_path, client)
    book = _book(out)
    last = book.scan()[0][-1]
    data = book.path.read_bytes()
    book.path.write_bytes(data[:last.start + (last.end - last.start) // 2])
    st = sweep_mod.status(out)
    assert (st["done"], st["pending"], st["bad"]) == (len(sw.tasks()) - 1, 1, 1)
    sweep_mod.run(sw, out, client=client, history="t")
    records = book.scan()[0]
    assert len(records) == len(sw.tasks()) and records[-1].task == last.task
    assert book.path.read_bytes()[:last.start] == data[:last.start]
    with xr.open_dataset(out) as ds:
        xr.testing.assert_identical(ds.load().drop_vars("wall_time"), first.drop_vars("wall_time"))


# -- --restart removes only what dvf made; the parts folder must be a folder --------------

def test_restart_keeps_files_dvf_did_not_make(tmp_path, client):
    sw, out, _ = _done_sweep(tmp_path, client)
    folder = sweep_mod.parts_dir(out)
    (folder / "thesis.tex").write_text("years of work")
    changed = tmp_path / "c.toml"
    changed.write_text(sw.text.replace("seed = 3", "seed = 5"))
    sweep_mod.prepare(sweep_mod.load_sweep(changed), out, restart=True)
    assert (folder / "thesis.tex").read_text() == "years of work"
    assert not _book(out).path.exists()


@pytest.mark.parametrize("kind", ["file", "symlink"])
def test_parts_path_that_is_not_a_folder_is_refused(tmp_path, kind):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out.nc"
    parts = sweep_mod.parts_dir(out)
    if kind == "file":
        parts.write_text("mine")
    else:
        (tmp_path / "elsewhere").mkdir()
        parts.symlink_to(tmp_path / "elsewhere")
    res = _cli("sweep", path, "-o", out, "--restart")
    assert res.exit_code == 2 and "not a folder" in res.stderr, res.output
    assert not out.exists() and (parts.read_text() == "mine" if kind == "file" else True)


# -- refusals that used to be tracebacks --------------------------------------------------

@pytest.mark.parametrize("address", ["notaurl", "http://127.0.0.1:8787", "tcp://127.0.0.1:1"])
def test_bad_scheduler_exits_2_and_writes_nothing(tmp_path, address):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    res = _cli("sweep", path, "-o", tmp_path / "out.nc", "--scheduler", address)
    assert res.exit_code == 2, res.output
    assert "--scheduler" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert _files(tmp_path) == ["s.toml"]


@pytest.mark.parametrize("address", ["tcp://nosuchhost.invalid:8786", "tcp://127.0.0.1",
                                     "tcp://127.0.0.1:99999", "tls://[::1]"])
def test_a_scheduler_nobody_can_listen_at_exits_2_at_once(tmp_path, address):
    """A host that does not resolve, an address without a port or with one out of range,
    and a tls:// address without dask's TLS settings are refused at once, not after dask's
    client has waited --connect-timeout (30 s) for them."""
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    t0 = time.monotonic()
    res = _cli("sweep", path, "-o", tmp_path / "out.nc", "--scheduler", address)
    assert res.exit_code == 2, res.output
    assert "--scheduler" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert time.monotonic() - t0 < 20.0
    assert _files(tmp_path) == ["s.toml"]


def test_a_refused_scheduler_is_tried_again_while_it_starts():
    """dvf.cli.sweeps._listening: a port that starts listening a second after the first try
    is found; one that refuses throughout is given up after the time allowed."""
    import socket
    import threading

    from dvf.cli.sweeps import _listening
    from dvf.errors import InputError

    port = _free_port()
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)

    def later():
        time.sleep(1.0)
        sock.bind(("127.0.0.1", port))
        sock.listen(1)

    thread = threading.Thread(target=later, daemon=True)
    thread.start()
    try:
        t0 = time.monotonic()
        _listening(f"tcp://127.0.0.1:{port}", "127.0.0.1", port, 5.0)
        assert 0.9 < time.monotonic() - t0 < 5.0
    finally:
        thread.join()
        sock.close()
    t0 = time.monotonic()
    with pytest.raises(InputError, match="refused"):
        _listening(f"tcp://127.0.0.1:{port}", "127.0.0.1", port, 1.0)
    assert 1.0 <= time.monotonic() - t0 < 3.0


@pytest.mark.parametrize("manifest", ["", "{broken", "[1, 2]", "folder"])
def test_status_with_a_broken_manifest_exits_2(tmp_path, manifest):
    folder = sweep_mod.parts_dir(tmp_path / "out.nc")
    folder.mkdir()
    if manifest == "folder":
        (folder / "sweep.json").mkdir()
    else:
        (folder / "sweep.json").write_text(manifest)
    res = _cli("status", tmp_path / "out.nc")
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.output


def test_fit_given_a_fits_file_exits_2(tmp_path, client):
    sw, out, ds = _done_sweep(tmp_path, client)
    fits = tmp_path / "out.fits.nc"
    assert _cli("fit", out, "-o", fits).exit_code == 0
    res = _cli("fit", fits, "-o", tmp_path / "again.nc")
    assert res.exit_code == 2 and "fits" in res.stderr, res.output


# -- everything refused before any compute, with exit 2 and one line naming the key ------

BAD_SWEEPS = [
    ("layers = [40, 80]", "layers = [40, 80]\nmu_d = [0.3, [0.3, 0.3]]", "grid.mu_d[1]"),
    ("layers = [40, 80]", "layers = [40, 80]\nrun = [{t_end = 1.0}, {t_end = 2.0}]", "grid.run"),
    ("seed = 3", "seed = 18446744073709551616", "sweep.seed"),
    ("seed = 3", "seed = 9223372036854775808", "sweep.seed"),
    ('mean = 3.0', 'mean = 3.0\nseed = 18446744073709551616', "base.profile.seed"),
    ("width = 0.01", "width = 1979-05-27", "base.width"),
    ("layers = [40, 80]", "layers = [40, 1979-05-27T07:32:00Z]", "grid.layers[1]"),
    ("layers = [40, 80]", "layers = [40, 99999999999999999999]", "grid.layers"),
    ("samples = 11", "samples = 1000000000", "base.run.samples"),
]


@pytest.mark.parametrize("old,new,key", BAD_SWEEPS, ids=[b[1][-24:] for b in BAD_SWEEPS])
def test_bad_sweeps_are_refused_before_any_compute(tmp_path, old, new, key):
    assert old in SWEEP
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.replace(old, new, 1))
    res = _cli("sweep", path, "-o", tmp_path / "out.nc")
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], res.stderr
    assert _files(tmp_path) == ["s.toml"]


@pytest.mark.parametrize("case", ["nested", "layers_1e12", "layers_huge", "dev_zero", "folder",
                                  "seed"])
def test_bad_scenes_are_refused_before_any_work(tmp_path, case):
    scene = tmp_path / "s.toml"
    args = []
    if case == "nested":
        scene.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    elif case == "layers_1e12":
        scene.write_text(SCENE.replace("layers = 20", "layers = 1000000000000"))
    elif case == "layers_huge":
        scene.write_text(SCENE.replace("layers = 20", "layers = 99999999999999999999"))
    elif case == "dev_zero":
        scene = Path("/dev/zero")
    elif case == "folder":
        scene = tmp_path / "d"
        scene.mkdir()
    else:
        scene.write_text(SCENE)
        args = ["--seed", str(2**64)]
    out = tmp_path / "out.nc"
    res = _cli("run", scene, "-o", out, *args)
    assert res.exit_code == 2, res.output
    assert not out.exists()
    if case not in ("seed", "folder"):  # (those are click's own usage errors)
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_ctrl_c_on_a_sweep_prints_one_line_and_exits_130(tmp_path):
    import signal

    path = tmp_path / "s.toml"
    path.write_text(SWEEP.replace("members = 6", "members = 2000").replace(
        "members_per_task = 4", "members_per_task = 10").replace(
        "layers = [40, 80]", "layers = [2000, 4000]"))
    out = tmp_path / "out.nc"
    proc = subprocess.Popen([sys.executable, "-m", "dvf.cli", "sweep", str(path), "-o",
                             str(out), "--workers", "2"], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    folder = sweep_mod.parts_dir(out)
    deadline = time.time() + 120
    while time.time() < deadline and not (folder.exists() and _book(out).scan()[0]):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    said = [line for line in err.splitlines() if line.startswith("dvf: interrupted")]
    assert len(said) == 1 and "tasks kept" in said[0] and "resume with: dvf sweep" in said[0]
    assert not Path(str(out) + ".lock").exists() and not out.exists()


# -- the plan before the work -------------------------------------------------------------

def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    res = _cli("sweep", path, "-o", tmp_path / "out.nc", "--dry-run")
    assert res.exit_code == 0, res.output
    sw = sweep_mod.load_sweep(path)
    assert f"plan: 4 point(s), {len(sw.tasks())} task(s) of up to 4 member(s)" in res.output
    assert "events per layer" in res.output and "ns per event" in res.output
    assert _files(tmp_path) == ["s.toml"]
    # the time the whole command takes: so far (its start and the plan), then the rest
    # (here the command runs in the test's process: so far is that process's age)
    assert re.search(r"about [0-9.]+ (s|min|h) in all on 2 worker\(s\) \([0-9.]+ (s|min|h) "
                     r"so far: dvf's start and this plan; then 2.5 s to start and stop them",
                     res.output)


def test_the_plan_counts_the_time_the_command_has_run():
    """The printed total is the time so far plus what is to come, less the kernels'
    loading, which the plan's calibration did here before the line is printed; the time
    so far is this process's, from the kernel's clock (this test process has run for at
    least the time since the test began)."""
    pl = {"points": 1, "tasks": 1, "members_per_task": 1, "task_bytes": 1.0,
          "output_bytes": 1.0, "seconds": 4.0, "wall_seconds": 10.0, "load_seconds": 1.5,
          "start_seconds": 2.5, "local": True, "workers": 2, "combine_seconds": 0.5,
          "events_per_layer": 1.0, "seconds_per_event": 1e-7, "seconds_per_task": 1e-3}
    assert plan_mod.total_seconds(pl, 3.0) == 3.0 + 10.0 - 1.5
    assert "about 12 s in all on 2 worker(s) (3 s so far" in plan_mod.format_plan(pl, 3.0)
    assert "about 10 s on 2 worker(s) (1.5 s to load the kernels here" in \
        plan_mod.format_plan(pl)
    assert [plan_mod._duration(x) for x in (3.456, 105.0, 130.0)] == ["3.5 s", "105 s",
                                                                       "2.17 min"]
    if not os.path.exists("/proc/uptime"):
        pytest.skip("no /proc here: the time so far is 0")
    so_far = plan_mod.seconds_so_far()
    assert so_far >= 0.5  # pytest's own start and imports, at least
    time.sleep(0.3)
    assert plan_mod.seconds_so_far() - so_far >= 0.25


def test_a_large_grid_shows_progress_while_it_is_validated(tmp_path):
    path = tmp_path / "s.toml"
    values = ", ".join(f"{0.3 + 1e-5 * i:.5f}" for i in range(1100))
    path.write_text(SWEEP.replace("layers = [40, 80]", f"layers = [40, 80]\nmu_d = [{values}]"))
    calls = []
    sw = sweep_mod.load_sweep(path, progress=lambda done, total: calls.append((done, total)))
    assert sw.n_points == 4400 and calls[-1] == (4400, 4400) and len(calls) == 9
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    small = tmp_path / "small.toml"
    small.write_text(SWEEP)
    calls.clear()
    sweep_mod.load_sweep(small, progress=lambda done, total: calls.append(done))
    assert calls == []  # small grids validate in no time: no bar


def test_plan_counts_and_sizes(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP + "\n[output]\nvelocity = true\n")
    sw = sweep_mod.load_sweep(path)
    pl = plan_mod.plan(sw, workers=2)
    assert pl["tasks"] == len(sw.tasks()) and pl["members_per_task"] == 4
    # at least every member's velocity history at the largest layer count
    assert pl["output_bytes"] >= 8 * 6 * 4 * len(sw.times) * 80
    assert pl["events_per_layer"] > 0 and pl["seconds_per_event"] > 0 and pl["seconds"] > 0
    with pytest.raises(store.InputError, match="members_per_task"):
        plan_mod.check_plan(dict(pl, worker_memory=1000.0), tmp_path)
    plan_mod.check_plan(dict(pl, worker_memory=1000.0), tmp_path, force=True)


def test_a_sweep_too_large_for_the_disk_is_refused_before_compute(tmp_path):
    """10^6 layers x 61 times x 1000 members of velocity: 488 GB, refused up front."""
    path = tmp_path / "s.toml"
    big = (SWEEP.replace("members = 6", "members = 1000").replace("members_per_task = 4\n", "")
           .replace("samples = 11", "samples = 61").replace("layers = [40, 80]",
                                                            "layers = [1000000]")
           + "\n[output]\nvelocity = true\n")
    path.write_text(big)
    res = _cli("sweep", path, "-o", tmp_path / "out.nc")
    assert res.exit_code == 2, res.output
    assert "-o" in res.stderr and "GiB" in res.stderr and "--force" in res.stderr
    assert _files(tmp_path) == ["s.toml"]


def test_ctrl_c_stops_a_stepping_run_within_a_second(tmp_path):
    """dt = 1e-10 over a second: 10^10 steps, stopped at once (the kernel runs a bounded
    number of steps a call; the event solver's calls were always bounded)."""
    import signal

    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("samples = 3", 'samples = 3\nsolver = "stepping"\ndt = 1e-10'))
    out = tmp_path / "out.nc"
    proc = subprocess.Popen([sys.executable, "-m", "dvf.cli", "run", str(scene), "-o",
                             str(out)], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    time.sleep(6)  # imports and kernel loading, then well into the run
    assert proc.poll() is None, proc.stderr.read()
    sent = time.time()
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=30)[1]
    assert time.time() - sent < 1.5, err
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    assert not out.exists()


def test_ctrl_c_while_the_kernels_compile_stops_once_they_are_compiled(tmp_path):
    """Ctrl-C during the first compilation (an empty kernel cache): numba cannot be
    stopped in the middle (interrupted, it can leave the kernel unusable: "RuntimeError:
    no compiled object yet"), so dvf says it stops once the kernel is compiled and then
    does: exit 130, no traceback, nothing written."""
    import signal

    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("samples = 3", 'samples = 3\nsolver = "stepping"\ndt = 1e-10'))
    out = tmp_path / "out.nc"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "dvf.cli", "run", str(scene), "-o",
                             str(out)], stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    first = proc.stderr.readline()
    assert "compiling the kernels" in first, first
    time.sleep(2)  # into the compilation (a minute or so with an empty cache)
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=300)[1]
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "stopping once the kernel being compiled is done" in err
    assert err.rstrip().endswith("dvf: interrupted; nothing written"), err
    assert not out.exists()


# -- a lost manifest, a kill during the clean-up ------------------------------------------

def _rerun(sw, out, client, **kw):
    sweep_mod.run(sw, out, client=client, history="t", **kw)
    with xr.open_dataset(out) as ds:
        return ds.load()


@pytest.mark.parametrize("manifest", ["missing", "garbage", "not a dict"])
@pytest.mark.parametrize("restart", [False, True])
def test_a_lost_manifest_resumes_from_the_journal(tmp_path, client, manifest, restart):
    """The journal's records name the sweep: the rerun (with --restart too) takes every
    task from them (wall times unchanged: nothing recomputed) and writes the manifest
    again."""
    sw, out, first = _done_sweep(tmp_path, client)
    out.unlink()
    path = sweep_mod.parts_dir(out) / "sweep.json"
    if manifest == "missing":
        path.unlink()
    else:
        path.write_text("{broken" if manifest == "garbage" else "[1, 2]")
    res = _cli("status", out)
    assert res.exit_code == 2 and "rerun the sweep" in res.stderr
    again = _rerun(sw, out, client, restart=restart)
    np.testing.assert_array_equal(again.wall_time.values, first.wall_time.values)
    assert json.loads(path.read_text())["digest"] == sw.digest


def test_an_empty_parts_folder_is_no_obstacle(tmp_path, client):
    """A kill between making the parts folder and writing its manifest."""
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    sw = sweep_mod.load_sweep(path)
    out = tmp_path / "out.nc"
    sweep_mod.parts_dir(out).mkdir()
    assert _rerun(sw, out, client).sizes["member"] == sw.members


def test_another_sweeps_journal_without_a_manifest_is_still_refused(tmp_path, client):
    sw, out, first = _done_sweep(tmp_path, client)
    out.unlink()
    (sweep_mod.parts_dir(out) / "sweep.json").unlink()
    other = tmp_path / "b.toml"
    other.write_text(SWEEP.replace("seed = 3", "seed = 4"))
    with pytest.raises(store.InputError, match="different sweep"):
        sweep_mod.run(sweep_mod.load_sweep(other), out, client=client, history="t")


@pytest.mark.parametrize("left", ["manifest", "journal", "both"])
def test_a_kill_during_the_clean_up_recomputes_nothing(tmp_path, client, left):
    """The output is written and the parts' removal was cut short: status says every task
    is done, and the rerun computes nothing and finishes the clean-up."""
    sw, out, first = _done_sweep(tmp_path, client)
    folder = sweep_mod.parts_dir(out)
    if left == "manifest":
        (folder / "journal.dvfj").unlink()
    elif left == "journal":
        (folder / "sweep.json").unlink()
    before = out.read_bytes()
    res = _cli("status", out)
    assert res.exit_code == 0, res.output
    assert "combined" in res.output
    if left == "manifest":  # the journal is gone: the output still holds every task
        assert "the output holds every task; the journal lacks" in res.output
    sweep_mod.run(sw, out, client=client, history="t", keep_parts=False)
    if left != "both":
        assert out.read_bytes() == before
    assert not folder.exists()


# -- more refusals that used to be tracebacks ---------------------------------------------

@pytest.mark.parametrize("text", [
    "a" + ".a" * 3000 + " = 1",                      # deep dotted key
    "[" + ".".join(["a"] * 3000) + "]",              # deep header
    "x = " + "[" * 3000 + "]" * 3000,                # deep array
])
def test_deeply_nested_files_exit_2(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    for command in ("run", "sweep"):
        res = _cli(command, path, "-o", tmp_path / "out.nc")
        assert res.exit_code == 2 and "nested" in res.stderr, res.output
        assert len(res.stderr.strip().splitlines()) == 1
    assert _files(tmp_path) == ["s.toml"]


@pytest.mark.parametrize("args,key", [
    (["-o", "x" * 300 + ".nc"], "-o"),
    (["-o", "/proc/x.nc"], "-o"),
    (["--member", str(2**70)], "--member"),
])
def test_outputs_and_members_beyond_what_can_be_written_exit_2(tmp_path, args, key):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    res = _cli("run", scene, *[a if not a.startswith("x") else tmp_path / a for a in args])
    assert res.exit_code == 2 and key in res.stderr, res.output
    assert "Traceback" not in res.output and _files(tmp_path) == ["s.toml"]


def test_a_smooth_profile_longer_than_can_be_made_exits_2(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace('kind = "white"', 'kind = "smooth"\ncorrelation = 1e6'))
    res = _cli("run", scene, "-o", tmp_path / "o.nc")
    assert res.exit_code == 2 and "profile.correlation" in res.stderr, res.output


@pytest.mark.parametrize("name", ["journal.dvfj", "journal.dvfj.tmp"])
def test_bookkeeping_names_that_are_folders_exit_2(tmp_path, name):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    (sweep_mod.parts_dir(tmp_path / "out.nc") / name).mkdir(parents=True)
    res = _cli("sweep", path, "-o", tmp_path / "out.nc", "--workers", 1)
    assert res.exit_code == 2 and name in res.stderr, res.output
    assert not (tmp_path / "out.nc").exists()


def test_a_deeply_nested_manifest_is_a_line_not_a_traceback(tmp_path):
    folder = sweep_mod.parts_dir(tmp_path / "out.nc")
    folder.mkdir()
    (folder / "sweep.json").write_text("[" * 5000 + "]" * 5000)
    res = _cli("status", tmp_path / "out.nc")
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.output


# -- Ctrl-C at every phase ------------------------------------------------------------------

def _interrupt(args, cwd, after=None, delay=0.0):
    """Start ``dvf ARGS`` (the console script) in its own process group, wait until its
    stderr shows ``after`` (if given) and ``delay`` more seconds, send SIGINT to the group
    as a terminal's Ctrl-C does: ``(exit code, seconds to exit, stderr)``."""
    import shutil
    import signal
    import threading

    proc = subprocess.Popen([shutil.which("dvf") or "dvf"] + [str(a) for a in args],
                            cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    chunks = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(
        lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    start = time.time()
    while after is not None and after not in "".join(chunks) and time.time() - start < 120:
        assert proc.poll() is None, "".join(chunks)
        time.sleep(0.01)
    time.sleep(delay)
    sent = time.time()
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=60)
    took = time.time() - sent
    reader.join(timeout=10)
    return proc.returncode, took, "".join(chunks)


@pytest.mark.parametrize("phase,after,delay", [
    ("imports", None, 0.3),
    ("validation", "validating the grid", 0.5),
    ("cluster start-up", "plan:", 0.05),
    ("tasks", "dashboard", 2.0),
])
def test_ctrl_c_at_every_phase_of_a_sweep_is_one_line_and_130(tmp_path, phase, after, delay):
    path = tmp_path / "s.toml"
    text = SWEEP.replace("members = 6", "members = 2000").replace(
        "members_per_task = 4", "members_per_task = 10").replace(
        "layers = [40, 80]", "layers = [2000, 4000]")
    if phase == "validation":  # 40 000 points: about 20 s of validation
        values = ", ".join(f"{0.3 + 1e-6 * i:.6f}" for i in range(10000))
        text = text.replace("layers = [2000, 4000]", f"layers = [40, 80]\nmu_d = [{values}]")
    path.write_text(text)
    code, took, err = _interrupt(["sweep", path, "-o", tmp_path / "out.nc"], tmp_path,
                                 after, delay)
    assert code == 130, err
    assert took < 1.5, (took, err)  # measured 0.03-0.4 s
    said = [line for line in err.splitlines() if line.strip()]
    assert said[-1].startswith("dvf: interrupted"), err
    for noise in ("Traceback", "Warning", "CancelledError", "Aborted"):
        assert noise not in err, err
    assert not (tmp_path / "out.nc").exists() and not (tmp_path / "out.nc.lock").exists()
    if phase == "tasks":
        assert "tasks kept; resume with: dvf sweep" in said[-1]
        res = _cli("sweep", path, "-o", tmp_path / "out.nc", "--workers", 2, "-q")
        assert res.exit_code == 0, res.output  # and it resumes


#: Ctrl-C delivered while the import system runs a weakref callback (as a module lock's
#: does), where Python cannot raise it: the console script is started on ``--version``
_LOST_CTRL_C = """
import builtins, os, signal, sys, time, weakref
import dvf_entry
real = builtins.__import__
def imp(name, *args, **kw):
    if name == "dvf.cli":
        class Lock:
            pass
        lock = Lock()
        def callback(_):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(20):
                time.sleep(0.01)
        ref = weakref.ref(lock, callback)
        del lock
    return real(name, *args, **kw)
builtins.__import__ = imp
sys.argv = ["dvf", "--version"]
dvf_entry.main()
"""


def test_ctrl_c_that_lands_in_an_import_callback_still_stops_the_start():
    """A Ctrl-C that lands in a callback of the import system is one Python cannot raise
    (it prints it as ignored and the import goes on, so a sweep interrupted then would run
    to its end with exit 0): the console script keeps it and stops with one line and 130
    once the import ends."""
    proc = subprocess.run([sys.executable, "-c", _LOST_CTRL_C], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "dvf: interrupted while starting; nothing written"], proc.stderr
    assert "version" not in proc.stdout


#: a worker process that starts just after exit_now's first look for children (as one a
#: cluster's thread starts while Ctrl-C ends the process) and would print under its line
_LATE_WORKER = """
import subprocess, sys
import psutil
from dvf.cli import common
real = psutil.Process.children
started = []
def children(self, recursive=False):
    got = real(self, recursive=recursive)
    if not started:
        started.append(subprocess.Popen([sys.executable, "-c",
            "import sys, time; time.sleep(30); sys.stderr.write('late worker')"]))
        with open(sys.argv[1], "w") as f:  # (this process's output is /dev/null by now)
            f.write(str(started[0].pid))
    return got
psutil.Process.children = children
common.exit_now(130, "dvf: interrupted")
"""


def test_ctrl_c_kills_a_worker_that_starts_while_the_process_ends(tmp_path):
    """dvf.cli.common.exit_now points standard output and error at /dev/null before it
    kills this process's children, and looks for them again until none comes: a worker
    that starts between its first look and the exit (as a local cluster's workers do
    while a Ctrl-C lands in its start, whose orphans print "EOFError: Ran out of input")
    prints nothing under the one line and is not left running."""
    import psutil

    pid_file = tmp_path / "late.pid"
    proc = subprocess.run([sys.executable, "-c", _LATE_WORKER, str(pid_file)],
                          capture_output=True, text=True, timeout=60)
    late = int(pid_file.read_text())
    try:
        assert proc.returncode == 130, proc.stderr
        assert proc.stderr.strip().splitlines() == ["dvf: interrupted"], proc.stderr
        gone = time.time() + 10
        while psutil.pid_exists(late) and psutil.Process(late).status() != "zombie":
            assert time.time() < gone, "the late worker is still running"
            time.sleep(0.05)
    finally:
        if psutil.pid_exists(late):
            psutil.Process(late).kill()


def test_ctrl_c_in_a_fit_writes_nothing(tmp_path, client):
    sw, out, first = _done_sweep(tmp_path, client)
    code, took, err = _interrupt(["fit", out, "--resamples", 100000], tmp_path, delay=3.0)
    assert code == 130 and took < 1.5, (took, err)
    assert err.strip().splitlines()[-1].startswith("dvf: interrupted"), err
    assert "Traceback" not in err and not (tmp_path / "out.fits.nc").exists()
    assert not list(tmp_path.glob(".out.fits.nc.*"))


# -- schedulers that never answer, have no workers, or lose them ----------------------------

def _server(mode):
    """A local TCP server on a free port that accepts and then says nothing, sends bytes
    first, or answers HTTP: ``(address, stop)``."""
    import socket
    import threading

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    held = []

    def serve():
        while True:
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            held.append(conn)
            if mode == "bytes":
                conn.sendall(b"\xff" * 64)
            elif mode == "http":
                conn.sendall(b"HTTP/1.0 200 OK\r\nContent-Length: 2\r\n\r\nok")

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{sock.getsockname()[1]}", sock.close


@pytest.mark.parametrize("mode", ["silent", "bytes", "http"])
def test_a_scheduler_address_that_is_not_one_exits_2_in_time(tmp_path, mode):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    address, stop = _server(mode)
    try:
        proc = subprocess.run([sys.executable, "-m", "dvf.cli", "sweep", str(path), "-o",
                               str(tmp_path / "out.nc"), "--scheduler", address,
                               "--connect-timeout", "2"], capture_output=True, text=True,
                              timeout=60)
    finally:
        stop()
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--scheduler" in lines[0], proc.stderr
    assert _files(tmp_path) == ["s.toml"]


def _dask(*args):
    import shutil

    return subprocess.Popen([shutil.which("dask") or "dask", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _free_port():
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_a_scheduler_without_workers_and_one_that_loses_them_exit_2(tmp_path):
    import signal

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--no-dashboard")
    worker = None
    try:
        path = tmp_path / "s.toml"
        path.write_text(SWEEP)
        time.sleep(3)
        cmd = [sys.executable, "-m", "dvf.cli", "sweep", str(path), "-o",
               str(tmp_path / "out.nc"), "--scheduler", address, "--worker-timeout", "3"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and "no worker joined" in proc.stderr, proc.stderr
        assert _files(tmp_path) == ["s.toml"]
        # a worker, then a sweep long enough to lose it in the middle
        worker = _dask("worker", address, "--nworkers", "1", "--nthreads", "1",
                       "--no-dashboard")
        time.sleep(4)
        path.write_text(SWEEP.replace("members = 6", "members = 20000").replace(
            "members_per_task = 4", "members_per_task = 10").replace(
            "layers = [40, 80]", "layers = [2000, 4000]"))
        run = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        out = tmp_path / "out.nc"
        # until a task is journaled: with no kernel cache the worker compiles them first
        # (a minute or more on the 2-core build machine)
        deadline = time.time() + 300
        while time.time() < deadline and not (sweep_mod.parts_dir(out).exists()
                                              and _book(out).scan()[0]):
            time.sleep(0.2)
        os.killpg(worker.pid, signal.SIGKILL)
        err = run.communicate(timeout=120)[1]
        assert run.returncode == 2, err
        assert "the scheduler has no workers; waiting up to 3 s" in err
        assert err.strip().splitlines()[-1].startswith("dvf: error: --scheduler: the "
                                                       "scheduler's workers left"), err
        assert "Traceback" not in err and not Path(str(out) + ".lock").exists()
        assert 0 < sweep_mod.status(out)["done"] < sweep_mod.status(out)["tasks"]
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()


def test_a_manifest_that_is_a_folder_exits_2(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    (sweep_mod.parts_dir(tmp_path / "out.nc") / "sweep.json").mkdir(parents=True)
    res = _cli("sweep", path, "-o", tmp_path / "out.nc", "--workers", 1)
    assert res.exit_code == 2 and "sweep.json" in res.stderr, res.output
    assert len(res.stderr.strip().splitlines()) == 1
