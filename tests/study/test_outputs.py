"""Nothing of the user's is replaced: an existing file is written over only when it is dvf's
own output of the very same job, or the user says so (--restart, --overwrite); dvf's
bookkeeping and a command's inputs are never outputs (dvf/outputs.py)."""

from pathlib import Path

import pytest
from click.testing import CliRunner

from dvf.cli import fits_name, main

from test_sweep import SWEEP
from test_sweep_safety import SCENE

ONE = SWEEP.replace('layers = [40, 80]\n"profile.kind" = ["white", "fbm"]',
                   "layers = [40]").replace("hurst = 0.4\n", "")


def _cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _refused(res, *words):
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for word in words:
        assert word in lines[0], lines[0]


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in Path(folder).rglob("*")
            if p.is_file()}


@pytest.fixture
def made(tmp_path):
    """A finished sweep on out.nc (sweep file a.toml), its fits, a run dataset r.nc, and
    b.toml: the same sweep with another seed."""
    (tmp_path / "a.toml").write_text(ONE)
    (tmp_path / "b.toml").write_text(ONE.replace("seed = 3", "seed = 99"))
    (tmp_path / "scene.toml").write_text(SCENE)
    assert _cli("sweep", tmp_path / "a.toml", "-o", tmp_path / "out.nc", "--workers", 1,
                "-q").exit_code == 0
    assert _cli("fit", tmp_path / "out.nc", "-q").exit_code == 0
    assert _cli("run", tmp_path / "scene.toml", "-o", tmp_path / "r.nc", "-q").exit_code == 0
    return tmp_path


def test_another_sweep_never_replaces_a_finished_output(made):
    before = _snapshot(made)
    for target in ("out.nc", "r.nc", "out.fits.nc", "scene.toml"):
        _refused(_cli("sweep", made / "b.toml", "-o", made / target, "--workers", 1),
                 target, "--restart")
    commented = made / "c.toml"
    commented.write_text("# one more comment\n" + ONE)
    _refused(_cli("sweep", commented, "-o", made / "out.nc", "--workers", 1), "out.nc")
    assert _snapshot(made) == {**before, Path("c.toml"): commented.read_bytes()}
    # the same sweep again has nothing to do; --restart replaces
    assert _cli("sweep", made / "a.toml", "-o", made / "out.nc", "-q").exit_code == 0
    assert (made / "out.nc").read_bytes() == before[Path("out.nc")]
    res = _cli("sweep", made / "b.toml", "-o", made / "out.nc", "--workers", 1, "--restart",
               "-q")
    assert res.exit_code == 0 and (made / "out.nc").read_bytes() != before[Path("out.nc")]


def test_run_and_fit_replace_only_their_own_job(made):
    before = _snapshot(made)
    assert _cli("run", made / "scene.toml", "-o", made / "r.nc", "-q").exit_code == 0
    _refused(_cli("run", made / "scene.toml", "-o", made / "r.nc", "--member", 1), "r.nc",
             "--overwrite")
    _refused(_cli("run", made / "scene.toml", "-o", made / "r.nc", "--forces"), "r.nc")
    _refused(_cli("run", made / "scene.toml", "-o", made / "out.nc"), "out.nc")
    assert _cli("fit", made / "out.nc", "-q").exit_code == 0  # the same fit: replaced
    _refused(_cli("fit", made / "out.nc", "--confidence", 0.9), "out.fits.nc", "--overwrite")
    _refused(_cli("fit", made / "out.nc", "-o", made / "r.nc"), "r.nc")
    after = _snapshot(made)
    assert after.keys() == before.keys() and after[Path("r.nc")] != b""
    assert after[Path("out.nc")] == before[Path("out.nc")]
    assert _cli("run", made / "scene.toml", "-o", made / "r.nc", "--member", 1,
                "--overwrite", "-q").exit_code == 0
    assert _cli("fit", made / "out.nc", "--confidence", 0.9, "--overwrite",
                "-q").exit_code == 0


def test_fits_names_keep_the_whole_dataset_name():
    assert fits_name("a/sweep.nc") == "a/sweep.fits.nc"
    assert fits_name("run.v1") != fits_name("run.v2")
    assert fits_name("run.v1") == "run.v1.fits.nc"


@pytest.mark.parametrize("name", ["out.nc.parts/journal.dvfj", "out.nc.parts/sweep.json",
                                  "out.nc.lock", "k.nc.parts", ".out.nc.x1.part"])
@pytest.mark.parametrize("command", ["run", "sweep", "fit"])
def test_bookkeeping_is_never_an_output(made, name, command):
    (made / "out.nc.parts").mkdir(exist_ok=True)
    (made / "out.nc.parts" / "journal.dvfj").write_bytes(b"journal")
    (made / "out.nc.parts" / "sweep.json").write_text("{}")
    before = _snapshot(made)
    first = {"run": made / "scene.toml", "sweep": made / "a.toml", "fit": made / "out.nc"}
    _refused(_cli(command, first[command], "-o", made / name), name.split("/")[0])
    assert _snapshot(made) == before


def test_report_refuses_fits_of_another_sweep_and_files_that_are_not_fits(made):
    assert _cli("sweep", made / "b.toml", "-o", made / "b.nc", "--workers", 1,
                "-q").exit_code == 0
    assert _cli("fit", made / "b.nc", "-q").exit_code == 0
    (made / "garbage.nc").write_bytes(b"\x89HDF\r\n\x1a\n" + b"x" * 100)
    (made / "short.nc").write_bytes((made / "out.fits.nc").read_bytes()[:300])
    before = _snapshot(made)
    for fits, word in (("b.fits.nc", "another sweep"), ("out.nc", "not a fits file"),
                       ("garbage.nc", "cannot be read"), ("short.nc", "cannot be read"),
                       ("missing.nc", "no such file")):
        _refused(_cli("report", made / "out.nc", "-o", made / "rep", "--fits", made / fits),
                 "--fits", word)
    assert _snapshot(made) == before and not (made / "rep").exists()


def test_report_writes_over_nothing_but_its_own_report(made):
    assert _cli("report", made / "out.nc", "-o", made / "rep", "-q").exit_code == 0
    first = _snapshot(made / "rep")
    assert _cli("report", made / "out.nc", "-o", made / "rep", "-q").exit_code == 0
    assert _snapshot(made / "rep").keys() == first.keys()
    assert _cli("sweep", made / "b.toml", "-o", made / "b.nc", "--workers", 1,
                "-q").exit_code == 0
    _refused(_cli("report", made / "b.nc", "-o", made / "rep"), "report.md", "--overwrite")
    # inputs under the names a report writes: refused, both left as they were
    (made / "rep" / "growth.png").write_bytes((made / "out.nc").read_bytes())
    before = _snapshot(made)
    _refused(_cli("report", made / "rep" / "growth.png", "-o", made / "rep", "--fits",
                  made / "out.fits.nc"), "input")
    user = made / "mine"
    user.mkdir()
    (user / "convergence.png").write_bytes(b"my figure")
    _refused(_cli("report", made / "out.nc", "-o", user), "convergence.png")
    assert _snapshot(made) == {**before, Path("mine/convergence.png"): b"my figure"}


def test_a_sweep_where_nothing_converged_gets_a_full_report(tmp_path):
    """Channels stopped long before they are one cluster, over two layer counts (so T
    against N has nothing to draw): the report is whole and says why."""
    (tmp_path / "s.toml").write_text(SWEEP.replace("t_end = 10.0", "t_end = 0.01").replace(
        '"profile.kind" = ["white", "fbm"]', "").replace("hurst = 0.4\n", ""))
    assert _cli("sweep", tmp_path / "s.toml", "-o", tmp_path / "s.nc", "--workers", 1,
                "-q").exit_code == 0
    res = _cli("report", tmp_path / "s.nc", "-o", tmp_path / "rep", "-q")
    assert res.exit_code == 0, res.output
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "no median T at 2 of 2 point(s): 6 of 6 members are not one cluster" in text
    assert "## Every fitted number" in text and "scaling.png" not in text


def test_demo_replaces_only_an_earlier_demo(tmp_path):
    folder = tmp_path / "d"
    folder.mkdir()
    (folder / "sweep.nc").write_bytes(b"my own data")
    _refused(_cli("demo", "-o", folder, "--members", 2, "--layers", 10, "--workers", 1),
             "sweep.nc", "--overwrite")
    assert (folder / "sweep.nc").read_bytes() == b"my own data"
    other = tmp_path / "e"
    for _ in range(2):  # an earlier demo's folder is the demo's own
        res = _cli("demo", "-o", other, "--members", 2, "--layers", 10, "--workers", 1, "-q")
        assert res.exit_code == 0, res.output
