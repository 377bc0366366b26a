"""Markdown reports with PNG figures from a sweep dataset and its fits (``dvf report``).

Figures (:mod:`.figures`): log-log growth curves of the fitted length with a
bootstrap band (percentile, over members) and the fit line drawn over its window;
below them the local slopes with each window drawn at its fitted beta (shaded:
its interval) and the predictions, one panel per combination of the keys other
than ``layers`` where more than 8 curves would share one, colour by layer count
and line style by profile kind; Kaplan-Meier survival curves of the convergence
time with ``t_end`` marked; median ``T`` against ``N`` where ``layers`` is swept.
Then a table (:mod:`.tables`) of every fitted number with its interval, window,
member count and prediction.
"""

import os
import tempfile
from pathlib import Path

from ...errors import InputError
from .. import fit as fit_mod, windows
from . import tables
from ..dataset import grid_of
from . import figures


#: how the report names each solver
def _has_pipe(sw):
    """Whether any point of the sweep is a pipe (swept, or in its base)."""
    return any(sw.scene(p).geometry == "pipe" for p in range(len(sw.points())))


def _solvers_text(sw):
    """The solvers the sweep's points ran, in words."""
    from ...solvers import SOLVERS

    names = sorted({sw.scene(p).solver for p in range(len(sw.points()))})
    return " and ".join(SOLVERS[n].description for n in names)


#: the files a report writes into its folder
REPORT_FILES = ("report.md", "growth.png", "convergence.png", "scaling.png", "profile.png",
                "regimes.png")


def _marker(ds):
    """The first line of a report: which sweep it is of (a comment in Markdown)."""
    return f"<!-- dvf report of sweep_sha256 {ds.attrs.get('sweep_sha256')} -->"


def claim_folder(folder, ds, inputs=(), overwrite=False, option="-o"):
    """Refuse a report folder where a report of ``ds`` would replace anything but a
    report of the same sweep (:func:`dvf.outputs.claim_folder`)."""
    from ...outputs import claim_folder as claim, first_line_is

    folder = Path(folder)
    marker = _marker(ds)
    return claim(folder, REPORT_FILES, lambda path: first_line_is(folder / "report.md", marker),
                 option, inputs, overwrite)


def open_fits(path, ds, option="--fits"):
    """The fits file at ``path``, refused unless it is a fits file of ``ds``'s sweep."""
    import xarray as xr

    from ...outputs import read_dataset_facts

    if not Path(path).is_file():
        raise InputError(option, f"{path}: no such file")
    facts = read_dataset_facts(path)
    if facts is None:
        raise InputError(option, f"{path} cannot be read as netCDF (not a fits file, or "
                         "truncated)")
    attrs, names = facts
    if "ci_method" not in names or "observable" not in attrs:
        raise InputError(option, f"{path} is not a fits file of `dvf fit`")
    if attrs.get("sweep_sha256") != ds.attrs.get("sweep_sha256"):
        raise InputError(option, f"{path} holds fits of another sweep (SHA-256 "
                         f"{str(attrs.get('sweep_sha256'))[:12]}..., the dataset's is "
                         f"{str(ds.attrs.get('sweep_sha256'))[:12]}...)")
    with xr.open_dataset(path) as f:
        return f.load()


def write_report(ds, fits, folder, title=None, echo=print, intro=""):
    """Write ``report.md`` and its PNG figures into ``folder``; returns the report's path.

    Everything is made in a temporary folder beside it and moved in at the end, so an
    error or an interrupt leaves the folder as it was."""
    folder = Path(folder)
    parent = folder.parent if str(folder.parent) else Path(".")
    with tempfile.TemporaryDirectory(prefix=f".{folder.name}.", suffix=".part",
                                     dir=parent) as tmp:
        made = _write_report(ds, fits, Path(tmp), title, echo, intro)
        folder.mkdir(exist_ok=True)
        for name in made:
            os.replace(Path(tmp) / name, folder / name)
    return folder / "report.md"


def _write_report(ds, fits, folder, title, echo, intro):
    """Write the report into ``folder``; returns the names of the files it made."""
    sw = grid_of(ds)
    fits = fit_mod.with_omitted(fits)
    files = figures.figures(ds, fits, sw, folder, echo)
    conf = int(round(100 * float(fits.attrs["confidence"])))
    obs = fits.attrs["observable"]
    runs = len(sw.points()) * sw.members
    lines = [_marker(ds), f"# {title or 'dvf report: sweep ' + sw.name}", ""]
    if intro:
        lines += [intro, ""]
    lines += [
        "## What was run", "",
        f"Sweep `{sw.name}`: {len(sw.points())} grid point(s) x {sw.members} member(s) = "
        f"{runs} runs of {_solvers_text(sw)}, master seed {sw.seed}; dvf "
        f"{ds.attrs.get('dvf_version', '?')}; command `{ds.attrs.get('history', '?')}`.",
        "Grid: " + ("; ".join(f"`{k}` = {v}" for k, v in zip(sw.keys, sw.values)) or "none")
        + ".", "",
        "Sweep file (its SHA-256 is `" + sw.digest + "`):", "", "```toml",
        sw.text.rstrip(), "```", ""]
    left_out = figures.growth_left_out(sw)
    if left_out:
        lines += [f"Plug growth is left out: {left_out}.", ""]
    else:
        lines += [
            "## Plug growth", "",
            f"Fitted length: `{obs}` ({windows.LENGTHS[obs]}), ensemble mean over members, "
            "fitted in log-log over the window shown. " + tables.window_text(fits, conf), "",
            f"![growth curves and local slopes]({files['growth']})", ""]
    lines += [
        "## Convergence time", "",
        "Time until the stack is a single cluster. Members not converged by `t_end` are "
        "censored there: the survival curves below (Kaplan-Meier) keep them, and the "
        "median counts them as later than every member that converged (so it is NaN when "
        "half or more are censored); mean and standard deviation are of the converged "
        "members only. The exponent of median T against N needs at least three N with "
        "less than half censored.", "",
        f"![survival curves of the convergence time]({files['convergence']})", ""]
    lines += [f"- {line}" for line in tables.reason_lines(fits)
              if line.startswith("no median T")] + [""]
    if "scaling" in files:
        lines += [f"![median T against N]({files['scaling']})", ""]
    if "profile" in files:
        lines += ["## Steady mu(I) flow", "",
                  "Where theory predicts a steady flow (a rough plate B, and at some "
                  "interface a stress ratio r_j between mu_s and mu_2), the velocity "
                  "profile at `t_end` beside the steady profile of E10: with a free "
                  "surface the discrete Bagnold profile, under a lid each interface at the "
                  "I its own r_j gives, and a stuck cap where r_j < mu_s (docs/model.md); "
                  "`flow_regime`, `profile_error` and `profile_exponent` in the fits say "
                  "how close it came.", "",
                  f"![steady profiles beside E10]({files['profile']})", ""]
    if "regimes" in files:
        lines += ["## The three regimes of a mu(I) incline", "",
                  "Surface velocity against time at each slope, and at `t_end` against the "
                  "slope beside E10, coloured by the regime `dvf fit` measured "
                  "(`flow_regime`; its prediction is `flow_regime_predicted`). Near a steady "
                  "state the flow relaxes to it in `relaxation_time`, beside E11.", "",
                  f"![the three regimes]({files['regimes']})", ""]
    pipe = _has_pipe(sw)
    lines += ["## Every fitted number", ""]
    if not left_out:
        lines += [tables.markdown_table(fits, conf, pipe), ""]
    if "flow_regime" in fits and bool((fits["flow_regime"] != "").any()):
        lines += [tables.flow_markdown(fits), ""]
    notes = tables.notes(fits, pipe, left_out)
    if notes:
        lines += ["## Notes", ""] + notes + [""]
    (folder / "report.md").write_text("\n".join(lines))
    return list(files.values()) + ["report.md"]


