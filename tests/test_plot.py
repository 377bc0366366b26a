"""dvf plot: a labelled PNG of any dvf dataset, refusing bad picks and foreign files."""

import pytest
from click.testing import CliRunner

import dvf
from dvf.cli import main

SWEEP = """[sweep]
name = "look"
members = 3
seed = 1
[base]
layers = 60
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 5.0
[base.run]
t_end = 10.0
samples = 21
spacing = "log"
[grid]
layers = [60, 120, 240, 480]
"profile.kind" = ["white", "random_walk"]
"""


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plot")
    (folder / "s.toml").write_text(SWEEP)
    _, ds = dvf.run_sweep(folder / "s.toml", folder / "s.nc", workers=1, keep_parts=False)
    dvf.write_netcdf(dvf.fit_dataset(ds), folder / "s.fits.nc")
    run = dvf.simulate({**{k: v for k, v in dvf.load_sweep(folder / "s.toml").base.items()},
                        "profile": {"kind": "white", "mean": 5.0}})
    dvf.write_netcdf(run, folder / "r.nc")
    return folder


def _plot(*args):
    return CliRunner().invoke(main, ["plot", *map(str, args)])


@pytest.mark.parametrize("name,var,title", [
    ("r.nc", None, "velocity profiles"), ("r.nc", "cluster_count", "against time"),
    ("s.nc", None, "mean over members of mean extremal plug width"),
    ("s.nc", "convergence_time", "convergence time against layers"),
    ("s.nc", "wall_time", "against layers"),
    ("s.fits.nc", None, "growth exponent beta against layers")])
def test_every_kind_of_dataset_gets_its_view(datasets, name, var, title):
    from PIL import Image

    from dvf.study import plot
    import xarray as xr

    args = [datasets / name] + ([var] if var else []) + ["-o", datasets / "x.png", "--overwrite"]
    res = _plot(*args)
    assert res.exit_code == 0, res.output
    with Image.open(datasets / "x.png") as image:
        assert image.size[0] > 600 and "dvf plot" in image.text["Description"]
    with xr.open_dataset(datasets / name) as ds:
        fig, _ = plot.figure(ds.load(), var)
        assert title in fig.axes[0].get_title()


def test_picks_and_refusals(datasets):
    out = datasets / "white.png"
    assert _plot(datasets / "s.nc", "--sel", "profile_kind=white", "--sel", "layers=120",
                 "-o", out).exit_code == 0
    again = _plot(datasets / "s.nc", "--sel", "profile_kind=white", "--sel", "layers=120",
                  "-o", out)
    assert again.exit_code == 0  # dvf's own plot of the same picks: replaced
    for args, key in (([datasets / "s.nc", "nope"], "VAR"),
                      ([datasets / "s.nc", "--sel", "kind=white"], "--sel kind"),
                      ([datasets / "s.nc", "--sel", "profile_kind=fbm"], "--sel profile_kind"),
                      # a grid value is one of the grid's, never the nearest of them
                      ([datasets / "s.nc", "--sel", "layers=100"], "--sel layers"),
                      ([datasets / "s.nc", "--sel", "layers"], "--sel"),
                      ([datasets / "s.toml"], str(datasets / "s.toml")),
                      ([datasets / "s.nc", "-o", datasets / "s.toml"], "-o")):
        res = _plot(*args, *([] if "-o" in map(str, args) else ["-o", datasets / "no.png"]))
        assert res.exit_code == 2 and f"dvf: error: {key}" in res.output, (args, res.output)
        assert not (datasets / "no.png").exists()
    other = _plot(datasets / "s.nc", "cluster_count", "-o", out)  # another plot's file
    assert other.exit_code == 2 and "not this plot" in other.output


def test_a_picked_time_is_the_nearest_output_time_and_the_title_says_which(datasets):
    """--sel t=... takes the nearest output time (a run: that one velocity profile; a
    sweep: the variable against the swept key then), and the title gives the time taken;
    a file that is not netCDF is refused in one line."""
    import xarray as xr

    from dvf.study import plot

    with xr.open_dataset(datasets / "r.nc") as ds:
        run = ds.load()
    t = float(run["t"].values[7])
    fig, _ = plot.figure(run, None, {"t": t * 1.01})
    assert f"velocity profile at t = {t:.4g} s" in fig.axes[0].get_title()
    assert len(fig.axes[0].lines) == 1
    with xr.open_dataset(datasets / "s.nc") as ds:
        fig, _ = plot.figure(ds.load(), None, {"t": t, "profile.kind": "white"})
    assert fig.axes[0].get_title().endswith(f"against layers at t = {t:.4g} s, "
                                            "profile_kind = white")
    res = _plot(datasets / "s.toml", "-o", datasets / "no.png")
    assert res.exit_code == 2 and res.output.count("\n") == 1 and "not a netCDF file" in res.output
