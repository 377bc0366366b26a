"""The documentation: its examples run, and it points only inside the repository."""

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what users get: the package, the scripts, the sweep files, the tests, the README and
#: docs/ (this file names the patterns it looks for, so it is left out)
SHIPPED = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
           *sorted((ROOT / "docs").glob("*.py")),
           *sorted((ROOT / "dvf").rglob("*.py")), *sorted((ROOT / "scripts").glob("*.py")),
           *sorted((ROOT / "sweeps").glob("*.toml")),
           *sorted(p for p in (ROOT / "tests").rglob("*.py") if p.name != "test_docs.py")]


def test_api_examples_run_as_written(tmp_path, monkeypatch):
    """Every example of docs/api.md, as a doctest, in an empty folder."""
    monkeypatch.chdir(tmp_path)
    result = doctest.testfile(str(ROOT / "docs" / "api.md"), module_relative=False,
                              optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                              verbose=False)
    assert result.attempted >= 20 and result.failed == 0, result


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_shipped_refers_outside_the_repository(path):
    """The team's notes beside the repository (physics.md, design.md, ../shared) are not
    what users get: code, scripts and docs cite files inside the repository only."""
    text = path.read_text()
    for pattern in (r"physics\.md", r"design\.md", r"\.\./shared", r"/work/", r"\bseed/0"):
        assert not re.search(pattern, text), f"{path.name} refers to {pattern}"


@pytest.mark.parametrize("path", [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))],
                         ids=lambda p: p.name)
def test_links_between_documents_resolve(path):
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", path.read_text()):
        if not target.endswith(".png"):
            assert (path.parent / target).exists(), f"{path.name}: {target}"


def test_public_api_is_exported():
    import dvf

    for name in dvf.__all__:
        assert getattr(dvf, name) is not None, name
    assert {"run_sweep", "load_sweep", "fit_dataset", "write_report"} <= set(dvf.__all__)


def test_readme_is_short_and_links_every_page_of_docs():
    """The README is for users (at most about 250 lines); everything else lives in docs/,
    and every page there is reachable from it."""
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f"](docs/{page.name})" in text, page.name


def test_the_tutorial_runs_from_a_scene_to_a_fitted_exponent(tmp_path):
    """docs/tutorial.py, the notebook as a percent-script, runs whole as users would run
    it, and reaches its fitted exponents and their interval."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "tutorial.py")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.count("beta = ") == 4 and "beta_inf = " in proc.stdout
    assert "beta.png" in proc.stdout and "one_member.png" in proc.stdout


def test_the_packing_study_runs_and_reports_every_part(tmp_path):
    """scripts/packing_study.py --quick writes its report and its three figures, with the
    band, the exponents against K beside the K = 0 predictions, and the E10 table."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "packing_study.py"),
                           "--quick", "-o", str(tmp_path / "out")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = (tmp_path / "out" / "report.md").read_text()
    for part in ("## 1. Shear bands", "## 2. Plug growth against K", "## 3. The mu(I) incline"):
        assert part in report
    assert "| K = 4, phi_0 - phi_c = 0.02, N = 40 | 1.00 |" in report  # one interface
    assert report.count("| white |") == 3 and "predicted (K = 0)" in report
    for name in ("bands.png", "band_profiles.png", "growth.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000, name
