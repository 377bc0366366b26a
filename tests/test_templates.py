"""dvf new: every template runs as written, and a file that is not one is never replaced."""

import tomllib

import pytest
from click.testing import CliRunner

import dvf
from dvf import templates
from dvf.cli import main


@pytest.mark.parametrize("kind", list(templates.SCENES))
def test_every_scene_template_runs_as_written(kind, tmp_path):
    res = CliRunner().invoke(main, ["new", "scene", str(tmp_path / "s.toml"), "--kind", kind])
    assert res.exit_code == 0 and res.output.strip() == str(tmp_path / "s.toml")
    text = (tmp_path / "s.toml").read_text()
    assert text.startswith(f"# dvf new scene --kind {kind}: ")
    ds = dvf.simulate(tmp_path / "s.toml")
    assert ds.sizes["t"] == tomllib.loads(text)["run"]["samples"]


@pytest.mark.parametrize("kind", list(templates.SWEEPS))
def test_every_sweep_template_runs_as_written(kind, tmp_path):
    path = tmp_path / "w.toml"
    assert CliRunner().invoke(main, ["new", "sweep", str(path), "--kind", kind]).exit_code == 0
    sw, ds = dvf.run_sweep(path, tmp_path / "w.nc", workers=1, keep_parts=False)
    assert ds.sizes["member"] == sw.members and int(ds["convergence_time"].size) > 0
    fits = dvf.fit_dataset(ds)
    assert ("flow_regime" if kind == "mu_of_i" else "beta") in fits


def test_a_file_is_replaced_only_when_it_is_the_template_as_written(tmp_path):
    path = tmp_path / "scene.toml"
    run = CliRunner().invoke
    assert run(main, ["new", "scene", str(path)]).exit_code == 0
    assert run(main, ["new", "scene", str(path)]).exit_code == 0  # the same text again
    path.write_text(path.read_text() + "# edited\n")
    res = run(main, ["new", "scene", str(path)])
    assert res.exit_code == 2 and "exists" in res.output
    assert path.read_text().endswith("# edited\n")
    assert run(main, ["new", "scene", str(path), "--overwrite"]).exit_code == 0
    assert not path.read_text().endswith("# edited\n")
    bad = run(main, ["new", "sweep", str(tmp_path / "x.toml"), "--kind", "graded_"])
    assert bad.exit_code == 2 and "did you mean graded?" in bad.output
    assert not (tmp_path / "x.toml").exists()


def test_the_help_names_every_template():
    text = " ".join(CliRunner().invoke(main, ["new", "--help"]).output.split())
    for kind in list(templates.SCENES) + list(templates.SWEEPS):
        assert kind in text, kind
