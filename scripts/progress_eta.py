"""How right the progress bar's remaining time is, measured on the bar itself.

Each case runs a real ``dvf`` command with ``DVF_PROGRESS_LOG`` set, so that the bar
writes every estimate it shows (``dvf/cli/progress.py``), and compares each estimate
with the time that actually followed until the bar ended:

- ``dvf run`` of an exact white-noise channel, of a stepping run and of a mu(I)
  channel of 10^6 layers, 1000 steps (500 with --quick; the mu(I) steps cost most at
  the start, and several times less once plugs have formed and each step is solved on
  the chain of plugs; at 10^5 layers the run takes about 1.5 s, about as long as the
  rate the bar's first estimate needs);
- ``dvf run`` of two harder cases: the dense mu(I) channel of
  ``scripts/bench_mu_of_i.py`` at 10^6 layers over 200 steps (100 with --quick), whose
  step cost falls tenfold, most of it within the first tenth of the run, faster than
  the power of the work done the bar carries the cost forward as; and an exact
  incline whose clusters can split, where the work of a run is not known until a
  member has finished (the bar's share is events over N - 1, then creeps) and its
  last events, on a few clusters of most of the stack, cost the most: its bar says
  that the time left is unknown, and its row shows no estimate ("-");
- ``dvf sweep`` from scratch on a local cluster, and on an existing scheduler with
  two workers started here (``dask scheduler`` / ``dask worker``);
- the same sweep resumed: interrupted (Ctrl-C) at about 40%, then run again.

    python scripts/progress_eta.py            # about five minutes on 2 cores
    python scripts/progress_eta.py --quick    # smaller cases

The table gives the estimate over the time that followed at the first estimate shown at
or past 10%, 25%, 50% and 75% of the bar, the worst over 10-90% (1 is a perfect
estimate; above 1 the bar promised more time than it took), and where the bar first
showed one ("-": none, the bar said the time left is unknown). The aim: within a
factor of 1.5 from 10% of the bar on, wherever an estimate is shown.
Figures vary with the machine's load: compare ratios, not seconds.
"""

import argparse
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dvf.cli.progress import WINDOW

CHANNEL = """width = 0.001
density = 1.0
pressure = 1.0
mu_s = 0.5
layers = {layers}
[profile]
kind = "white"
mean = 3.0
[run]
"""

# scripts/bench_mu_of_i.py's white-noise channel: its first steps cost ten times its late
# ones, most of the fall within the first tenth of 200 steps
DENSE = """width = 0.001
density = 1500.0
pressure = 100.0
mu_s = 0.5
layers = {layers}
[friction]
law = "mu_of_i"
mu_2 = 0.8
i_0 = 0.3
[profile]
kind = "white"
mean = 1.0
amplitude = 0.1
seed = 1
[run]
"""

SWEEP = """[sweep]
name = "eta"
members = {members}
seed = 1
members_per_task = 4

[base]
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
layers = 1000
[base.profile]
kind = "white"
mean = 5.0
[base.run]
t_end = 1000.0
samples = 41
spacing = "log"

[grid]
layers = {layers}
"""


def dvf(*args, env=None, **kw):
    return subprocess.Popen([sys.executable, "-m", "dvf.cli", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kw)


def read_log(path):
    """``(time, fraction, eta)`` of every estimate, and the time the bar ended."""
    rows, end = [], None
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if parts[1] == "end":
            end = float(parts[0])
        else:
            rows.append((float(parts[0]), float(parts[1]), float(parts[2])))
    return rows, end


def ratios(rows, end):
    """Estimate over the time that followed at the first estimate shown at or past each
    mark, the worst over 10-90%, and the share of the bar where the first was shown."""
    def at(mark):
        for t, f, eta in rows:
            if mark <= f < 1.0 and not math.isnan(eta) and end - t > 0:
                return eta / (end - t)
        return math.nan
    inside = [eta / (end - t) for t, f, eta in rows
              if 0.1 <= f <= 0.9 and not math.isnan(eta) and end - t > 0.5]
    worst = max(inside, key=lambda r: max(r, 1 / r)) if inside else math.nan
    first = next((f for t, f, eta in rows if f < 1.0 and not math.isnan(eta)), math.nan)
    return [at(m) for m in (0.10, 0.25, 0.50, 0.75)] + [worst, first]


def timed(name, args, folder, logs, env_extra=None, interrupt_at=None):
    log = Path(logs) / f"{name.replace(' ', '_').replace('/', '_')}.log"
    log.unlink(missing_ok=True)
    env = dict(os.environ, DVF_PROGRESS_LOG=str(log), **(env_extra or {}))
    t0 = time.time()
    proc = dvf(*args, env=env)
    if interrupt_at is not None:  # Ctrl-C once the bar passes this fraction
        while proc.poll() is None:
            time.sleep(0.2)
            if log.exists():
                rows = [ln.split() for ln in log.read_text().splitlines()]
                if any(r[1] != "end" and float(r[1]) >= interrupt_at for r in rows):
                    proc.send_signal(signal.SIGINT)
                    break
    err = proc.communicate(timeout=1800)[1]
    if proc.returncode not in (0, 130):
        raise SystemExit(f"{name}: exit {proc.returncode}\n{err}")
    return log, time.time() - t0


def free_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller cases")
    ap.add_argument("--logs", metavar="DIR", help="keep every case's progress log in DIR")
    args = ap.parse_args()
    s = 0.5 if args.quick else 1.0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        logs = Path(args.logs) if args.logs else folder
        logs.mkdir(parents=True, exist_ok=True)
        scenes = {
            "run: exact, 10^7 layers, log-spaced output": CHANNEL.format(
                layers=int(10_000_000 * s)).replace("mu_s", "mu_d = 0.3\nmu_s")
            + "t_end = 100.0\nsamples = 61\nspacing = \"log\"\n",
            "run: stepping, white noise": CHANNEL.format(layers=int(100_000 * s))
            .replace("mu_s", "mu_d = 0.3\nmu_s")
            + "solver = \"stepping\"\ndt = 1e-4\nt_end = 1.0\nsamples = 11\n",
            "run: mu(I), white noise, 10^6 layers": CHANNEL.format(layers=1_000_000).replace(
                "[profile]", "[friction]\nlaw = \"mu_of_i\"\nmu_2 = 0.8\ni_0 = 0.3\n[profile]")
            + f"dt = 1e-3\nt_end = {s:g}\nsamples = 11\n",
            "run: mu(I), dense channel, 10^6 layers": DENSE.format(layers=1_000_000)
            + f"dt = 1e-3\nt_end = {0.2 * s:g}\nsamples = 5\n",
            "run: exact incline, clusters split": CHANNEL.format(layers=int(1_000_000 * s))
            .replace("mu_s", "mu_d = 0.3\ntilt = 10.0\nmu_s").replace(
                'kind = "white"\nmean = 3.0', 'kind = "random_walk"\nmean = 0.0\namplitude = 0.01')
            + "t_end = 1.0\nsamples = 11\n",
        }
        for i, (name, text) in enumerate(scenes.items()):
            path = folder / f"scene{i}.toml"
            path.write_text(text)
            small = folder / f"small{i}.toml"  # compiled before it is timed
            small.write_text(text.replace(f"layers = {text.split('layers = ')[1].split()[0]}",
                                          "layers = 50"))
            dvf("run", str(small), "-o", str(folder / f"small{i}.nc"), "-q").communicate()
            log, wall = timed(name, ["run", str(path), "-o", str(folder / f"r{i}.nc"),
                                     "--no-velocity", "--no-events"], folder, logs)
            rows.append((name, wall, *ratios(*read_log(log))))
        sweep = folder / "sweep.toml"
        sweep.write_text(SWEEP.format(members=int(2000 * s), layers=[3000, 10000, 30000]))
        out = folder / "sweep.nc"
        log, wall = timed("sweep local", ["sweep", str(sweep), "-o", str(out)], folder, logs)
        rows.append(("sweep: local cluster, from scratch", wall, *ratios(*read_log(log))))
        out.unlink()
        timed("sweep cut", ["sweep", str(sweep), "-o", str(out), "--keep-parts"], folder, logs,
              interrupt_at=0.4)
        log, wall = timed("sweep resumed", ["sweep", str(sweep), "-o", str(out)], folder, logs)
        rows.append(("sweep: resumed after Ctrl-C at 40%", wall, *ratios(*read_log(log))))
        out.unlink()
        port = free_port()
        dask = shutil.which("dask") or "dask"
        procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port",
                                   str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)]
        time.sleep(3)
        procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers",
                                       "2", "--nthreads", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True))
        try:
            log, wall = timed("sweep scheduler", ["sweep", str(sweep), "-o", str(out),
                                                  "--scheduler", f"tcp://127.0.0.1:{port}"],
                              folder, logs)
            rows.append(("sweep: --scheduler, two workers", wall, *ratios(*read_log(log))))
        finally:
            for p in procs:
                os.killpg(p.pid, signal.SIGTERM)
    print("estimate of the time left / the time that followed, at the first estimate shown")
    print(f"at or past each share of the bar (it shows one once {WINDOW:g} s of rate is "
          "measured)")
    print(f"{'case':42s} {'wall (s)':>8s} {'10%':>6s} {'25%':>6s} {'50%':>6s} {'75%':>6s} "
          f"{'worst 10-90%':>13s} {'first shown':>12s}")
    def cell(x, width, form):
        return f"{'-':>{width}s}" if math.isnan(x) else f"{x:{width}{form}}"

    for name, wall, *r in rows:
        print(f"{name:42s} {wall:8.1f} " + " ".join(cell(x, 6, ".2f") for x in r[:4])
              + f" {cell(r[4], 13, '.2f')} {cell(r[5], 11, '.0%')}")


if __name__ == "__main__":
    main()
