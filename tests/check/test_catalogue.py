"""``dvf check``: the catalogue of stiff and extreme cases (docs/model.md, last section), and
bad input fuzzed through the scene and sweep readers."""

import datetime
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from click.testing import CliRunner
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from dvf.check import catalogue as check
from dvf.cli import main
from helpers import assert_cf


def test_check_quick_passes_and_writes_its_table(tmp_path):
    out = tmp_path / "check.nc"
    res = CliRunner().invoke(main, ["check", "--quick", "-o", str(out)])
    assert res.exit_code == 0, res.output
    with xr.open_dataset(out) as ds:
        assert ds.passed.all()
        names = set(ds.case.values.tolist())
        assert {"N = 1", "P = 0", "tilt at critical", "jam after motion",
                "mu(I): slope just above mu_2", "mu(I): i_0 = 1e7"} <= names
        ev = ds.where((ds.solver == "event") & (ds.skipped == 0), drop=True)
        assert (ev.momentum_residual <= check.MOMENTUM_TOL).all()
        assert set(ds.solver.values.tolist()) == {"event", "stepping", "regularized"}
        passed, skipped, failed = check.counts(ds)
    assert "| case | solver | result |" in res.stdout
    assert skipped > 0 and failed == 0  # knife-edge cases are not run by the other solvers
    assert f"{passed} passed, {skipped} skipped, 0 failed" in res.stderr
    assert "skip" in res.stdout
    assert_cf(out)


def test_a_failing_case_fails_the_check(monkeypatch, tmp_path):
    cases = check.catalogue()[:1]
    cases[0].check = lambda scene, res: (False, "forced failure")
    monkeypatch.setattr(check, "catalogue", lambda: cases)
    res = CliRunner().invoke(main, ["check", "--quick", "-o", str(tmp_path / "c.nc")])
    assert res.exit_code == 1 and "FAIL" in res.stderr


def test_exact_checks_are_not_vacuous():
    """The case checks reject a wrong answer: a rigid plug off by 1e-9, motion where the
    stack must rest, asymmetry."""
    from dvf.scene import Scene
    from dvf.solvers import event

    case = {c.name: c for c in check.catalogue()}
    sc = Scene.from_dict(case["already one plug"].table)
    res = event.solve(sc, sc.initial_velocities(1))
    assert check._rigid(sc, res)[0]
    res.velocity[0, -1] *= 1 + 1e-9
    assert not check._rigid(sc, res)[0]
    sc = Scene.from_dict(case["all at rest, held"].table)
    res = event.solve(sc, sc.initial_velocities(1))
    assert check._at_rest(sc, res)[0]
    res.velocity[0, -1, 3] = 1e-300
    assert not check._at_rest(sc, res)[0]
    sc = Scene.from_dict(case["symmetric, simultaneous events"].table)
    res = event.solve(sc, sc.initial_velocities(1))
    assert check._symmetric(sc, res)[0]
    res.velocity[0, -1, 0] += 1e-6
    assert not check._symmetric(sc, res)[0]


VALID = {
    "layers": 5, "width": 0.01, "density": 1500.0, "pressure": 100.0, "mu_d": 0.3,
    "mu_s": 0.5, "tilt": 0.0, "plate_a": "rough", "plate_b": "rough", "onset": "ratio",
    "profile": {"kind": "values", "values": [1.0, 2.0, 3.0, 4.0, 5.0]},
    "run": {"t_end": 1.0, "samples": 3},
}

NASTY = [None, True, -1, 0, 1, 2.5, -0.0, 1e308, -1e308, 1e-308, math.nan, math.inf,
         -math.inf, "", "x", "rough", [], [1.0], [math.nan], {}, {"kind": "white"},
         # found by the hostile pass of issue 12: huge integers, dates, nested lists
         10**12, 2**63, 2**64, 99999999999999999999, datetime.date(1979, 5, 27),
         datetime.datetime(1979, 5, 27, 7, 32, tzinfo=datetime.timezone.utc), [[0.3, 0.3]],
         # issue 31: integers far beyond int64 in every numeric key, tiny floats
         10**30, -(2**70), 5e-324]


def _toml_value(v):
    if isinstance(v, (datetime.date, datetime.datetime)):
        return v.isoformat()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml(table):
    lines, subs = [], []
    for k, v in table.items():
        if v is None:
            continue
        if isinstance(v, dict):
            subs.append((k, v))
        else:
            lines.append(f"{json.dumps(k)} = {_toml_value(v)}")
    for k, sub in subs:
        lines.append(f"[{k}]")
        lines += [f"{json.dumps(kk)} = {_toml_value(vv)}" for kk, vv in sub.items()
                  if vv is not None]
    return "\n".join(lines) + "\n"


edits = st.lists(st.tuples(
    st.sampled_from(["layers", "width", "density", "pressure", "mu_d", "mu_s", "tilt",
                     "plate_a", "onset", "gravity", "extra", "profile.kind",
                     "profile.values", "profile.seed", "run.t_end", "run.samples",
                     "run.solver", "run.dt", "run.times", "run.spacing", "run.max_events",
                     "run.t_first", "profile.mean", "profile.amplitude",
                     "profile.correlation"]),
    st.sampled_from(NASTY)), min_size=1, max_size=3)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits, st.booleans())
@example(edit=[("run.max_events", 1)], broken=False)  # a run that fails: exit 1, one line
def test_fuzzed_scene_files_end_in_one_line_and_never_a_traceback(tmp_path, edit, broken):
    table = json.loads(json.dumps(VALID))
    for key, value in edit:
        target = table
        parts = key.split(".")
        for part in parts[:-1]:
            target = target.setdefault(part, {})
        target[parts[-1]] = value
    text = _toml(table)
    if broken:
        text = text[: len(text) // 2] + "= = ["
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    path = folder / "s.toml"
    path.write_text(text)
    out = folder / "out.nc"
    res = CliRunner().invoke(main, ["run", str(path), "-o", str(out), "--quiet"])
    # 1: a run that fails (more than run.max_events events), as documented
    assert res.exit_code in (0, 1, 2), (text, res.output, res.exception)
    if res.exit_code in (1, 2):
        lines = res.stderr.strip().splitlines()
        lead = "dvf: error: " if res.exit_code == 2 else "dvf: run failed: "
        assert len(lines) == 1 and lines[0].startswith(lead), res.stderr
        assert sorted(p.name for p in folder.iterdir()) == ["s.toml"]
    else:
        assert not np.isnan(xr.open_dataset(out).velocity.values).any()


SWEEP_EDITS = st.lists(st.tuples(
    st.sampled_from(["sweep.members", "sweep.seed", "sweep.name", "sweep.members_per_task",
                     "sweep.extra", "grid.layers", "grid.mu_d", "grid.profile.kind",
                     "output.observables", "output.velocity", "base.layers", "base.run.t_end",
                     "extra.x"]),
    st.sampled_from(NASTY + [[1, 2], [0.1, 0.1], ["white", "fbm"]])), min_size=1, max_size=3)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(SWEEP_EDITS, st.booleans())
def test_fuzzed_sweep_files_are_read_or_refused_with_an_input_error(tmp_path, edit, broken):
    """The sweep reader either returns a sweep or raises InputError (exit 2 with one line
    in the CLI); nothing else escapes."""
    from dvf.study import sweep as sweep_mod
    from dvf.errors import InputError

    table = {"sweep": {"name": "f", "members": 2, "seed": 1},
             "base": json.loads(json.dumps(VALID)), "grid": {"mu_d": [0.1, 0.2]}}
    for key, value in edit:
        section, rest = key.split(".", 1)
        target = table.setdefault(section, {})
        if section == "grid" and rest.startswith("profile."):
            rest = json.dumps(rest)  # a dotted grid key is one quoted TOML key
            target[rest] = value
            continue
        parts = rest.split(".")
        for part in parts[:-1]:
            target = target.setdefault(part, {})
        if isinstance(target, dict):
            target[parts[-1]] = value
    lines = []
    for section, body in table.items():
        if isinstance(body, dict):
            flat = {k: v for k, v in body.items() if not isinstance(v, dict)}
            lines.append(f"[{section}]")
            lines += [f"{k if k.startswith(chr(34)) else json.dumps(k)} = {_toml_value(v)}"
                      for k, v in flat.items() if v is not None]
            for k, v in body.items():
                if isinstance(v, dict):
                    lines.append(f"[{section}.{k}]")
                    lines += [f"{json.dumps(kk)} = {_toml_value(vv)}" for kk, vv in v.items()
                              if vv is not None and not isinstance(vv, dict)]
    text = "\n".join(lines) + "\n"
    if broken:
        text = text[: len(text) // 2] + "[[["
    path = Path(tempfile.mkdtemp(dir=tmp_path)) / "s.toml"
    path.write_text(text)
    try:
        sw = sweep_mod.load_sweep(path)
    except InputError as err:
        assert "\n" not in str(err) and err.key
    else:
        assert sw.n_points >= 1


def test_check_and_work_precision_replace_only_their_own_outputs(tmp_path):
    """dvf check's table and the work-precision folder follow the rule of every output:
    a user's file of the same name is refused before any work, and left as it was."""
    mine = tmp_path / "check.nc"
    mine.write_bytes(b"my table")
    res = CliRunner().invoke(main, ["check", "--quick", "-o", str(mine)])
    assert res.exit_code == 2 and "--overwrite" in res.stderr, res.output
    assert mine.read_bytes() == b"my table"
    folder = tmp_path / "wp"
    folder.mkdir()
    (folder / "report.md").write_text("my notes\n")
    res = CliRunner().invoke(main, ["bench", "work-precision", "--quick", "-o", str(folder)])
    assert res.exit_code == 2 and "report.md" in res.stderr, res.output
    assert (folder / "report.md").read_text() == "my notes\n"
