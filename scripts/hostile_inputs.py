"""Hostile scene and sweep files through the command line: how each ends.

    python scripts/hostile_inputs.py [--scenes 1500] [--sweeps 600] [--seed 31] [--packing]

Draws files as the fuzz tests of ``tests/check/test_catalogue.py`` do (each with one
to three keys set to hostile values: huge integers, NaN, infinities, dates, lists,
tables, empty strings; a fifth of them cut off mid-line), runs each scene with
``dvf run`` and each sweep with ``dvf sweep --dry-run`` in a folder of its own, and
counts the outcomes: exit 0, exit 1 or 2 with one line and nothing written, and
anything else (a traceback, more lines, a file left behind), printing the first few
of those. ``--packing`` gives every scene a valid ``[packing]`` table first and adds its
keys to those set. A measurement: whatever the numbers are, they are printed.
"""

import argparse
import collections
import json
import random
import sys
import tempfile
from pathlib import Path

from click.testing import CliRunner

TESTS = Path(__file__).resolve().parent.parent / "tests"
sys.path[:0] = [str(TESTS / "check"), str(TESTS)]  # the generators and their helpers
from test_catalogue import NASTY, VALID, _toml, _toml_value  # noqa: E402

from dvf.cli import main  # noqa: E402

SCENE_KEYS = ["layers", "width", "density", "pressure", "mu_d", "mu_s", "tilt", "plate_a",
              "onset", "gravity", "extra", "profile.kind", "profile.values", "profile.seed",
              "run.t_end", "run.samples", "run.solver", "run.dt", "run.times", "run.spacing",
              "run.max_events", "run.t_first", "profile.mean", "profile.amplitude",
              "profile.correlation"]
PACKING = {"phi_0": 0.62, "phi_c": 0.6, "dilatancy": 1.0}
PACKING_KEYS = ["packing.phi_0", "packing.phi_c", "packing.dilatancy", "packing.a",
                "packing.extra", "friction.law"]
SWEEP_KEYS = ["sweep.members", "sweep.seed", "sweep.name", "sweep.members_per_task",
              "sweep.extra", "grid.layers", "grid.mu_d", "grid.profile.kind",
              "output.observables", "output.velocity", "base.layers", "base.run.t_end",
              "extra.x", "grid.width", "grid.pressure"]
SWEEP_VALUES = NASTY + [[1, 2], [0.1, 0.1], ["white", "fbm"], list(range(1, 101)),
                        [10**30, 10**31]]


def _set(table, key, value):
    parts = key.split(".")
    for part in parts[:-1]:
        table = table.setdefault(part, {})
        if not isinstance(table, dict):
            return
    table[parts[-1]] = value


def scene_text(rng, packing=False):
    table = json.loads(json.dumps(VALID))
    keys = SCENE_KEYS
    if packing:
        table["packing"] = dict(PACKING)
        keys = SCENE_KEYS + PACKING_KEYS * 3
    for _ in range(rng.randint(1, 3)):
        _set(table, rng.choice(keys), rng.choice(NASTY))
    return _toml(table)


def sweep_text(rng):
    table = {"sweep": {"name": "f", "members": 2, "seed": 1},
             "base": json.loads(json.dumps(VALID)), "grid": {"mu_d": [0.1, 0.2]}}
    for _ in range(rng.randint(1, 3)):
        key, value = rng.choice(SWEEP_KEYS), rng.choice(SWEEP_VALUES)
        if key.startswith("grid.profile."):  # one quoted dotted grid key
            table["grid"][json.dumps(key[len("grid."):])] = value
        else:
            _set(table, key, value)
    lines = []

    def emit(prefix, body):
        lines.append(f"[{prefix}]")
        lines.extend(f"{k if k.startswith(chr(34)) else json.dumps(k)} = {_toml_value(v)}"
                     for k, v in body.items() if not isinstance(v, dict) and v is not None)
        for k, v in body.items():
            if isinstance(v, dict):
                emit(f"{prefix}.{k}", v)

    for section, body in table.items():
        if isinstance(body, dict):
            emit(section, body)
    return "\n".join(lines) + "\n"


def trial(root, k, text, command):
    folder = root / str(k)
    folder.mkdir()
    (folder / "s.toml").write_text(text)
    args = [command, str(folder / "s.toml"), "-o", str(folder / "o.nc")]
    res = CliRunner().invoke(main, args + (["-q"] if command == "run" else ["--dry-run"]))
    lines = res.stderr.strip().splitlines()
    clean = sorted(p.name for p in folder.iterdir()) == ["s.toml"]
    if res.exit_code == 0 and (command == "run" or clean):
        return "exit 0", None
    lead = {1: "dvf: run failed: ", 2: "dvf: error: "}.get(res.exit_code)
    if lead and len(lines) == 1 and lines[0].startswith(lead) and clean:
        return f"exit {res.exit_code}, one line, nothing written", None
    return "other", (text, res.exit_code, res.output[-300:])


def main_():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=1500)
    ap.add_argument("--sweeps", type=int, default=600)
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--packing", action="store_true", help="scenes with a [packing] table")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    root = Path(tempfile.mkdtemp(prefix="dvf-hostile-"))
    for command, count, make in (("run", args.scenes,
                                  lambda r: scene_text(r, args.packing)),
                                 ("sweep", args.sweeps, sweep_text)):
        tally, odd = collections.Counter(), []
        for k in range(count):
            text = make(rng)
            if rng.random() < 0.2:
                text = text[: len(text) // 2] + "= = ["
            outcome, case = trial(root, f"{command}{k}", text, command)
            tally[outcome] += 1
            if case:
                odd.append(case)
        print(f"dvf {command}: {count} files: " + ", ".join(f"{v} {k}" for k, v in
                                                            sorted(tally.items())))
        for case in odd[:3]:
            print("   ", case)


if __name__ == "__main__":
    main_()
