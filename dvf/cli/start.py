"""``dvf new`` (a commented scene or sweep file to start from) and ``dvf plot`` (a quick
look at any dvf dataset)."""

import click

from ..errors import InputError
from .app import main
from .common import OVERWRITE, fail_input


@main.command("new")
@click.argument("what", type=click.Choice(["scene", "sweep"]))
@click.argument("path", required=False, type=click.Path(dir_okay=False))
@click.option("--kind", default=None, help="The template: for a scene channel (default), "
              "incline, pipe, mu_of_i or packing; for a sweep coarsening (default), graded or "
              "mu_of_i.")
@OVERWRITE
def new_cmd(what, path, kind, overwrite):
    """Write a commented WHAT file (scene or sweep) to PATH [default: WHAT.toml] that runs
    as written: dvf run scene.toml -o out.nc, or dvf sweep sweep.toml -o out.nc."""
    from .. import outputs, templates

    path = path or f"{what}.toml"
    try:
        registry = templates.SCENES if what == "scene" else templates.SWEEPS
        text = templates.text(what, kind or next(iter(registry)))
        out = outputs.check_path(path, "PATH")
        if out.exists() and not overwrite and out.read_text(errors="replace") != text:
            raise InputError("PATH", f"{out} exists (and is not this template as dvf wrote "
                             "it): give another name, or --overwrite to replace it")
    except InputError as err:
        fail_input(err)
    out.write_text(text)
    click.echo(str(out))


@main.command("plot")
@click.argument("dataset", type=click.Path(dir_okay=False))
@click.argument("var", required=False)
@click.option("--sel", "sel", multiple=True, metavar="KEY=VALUE",
              help="Pick a value of a dimension first (repeatable): --sel profile_kind=white.")
@click.option("-o", "--output", type=click.Path(), default=None,
              help="PNG file to write [default: DATASET with .png, or .VAR.png].")
@OVERWRITE
def plot_cmd(dataset, var, sel, output, overwrite):
    """A labelled PNG of the most useful view of DATASET (a dvf run, sweep or fits
    dataset), or of its variable VAR: velocity profiles over time, a per-member variable
    against time per grid point, fitted numbers against a swept key."""
    import xarray as xr

    from .. import outputs, overrides
    from ..study import plot

    stem = dataset[:-3] if dataset.endswith(".nc") else dataset
    out = output or (f"{stem}.{var}.png" if var else f"{stem}.png")
    try:
        for item in sel:
            if "=" not in item:
                raise InputError("--sel", f"{item!r}: a pick is KEY=VALUE (for example "
                                 "--sel profile_kind=white)")
        picks = {key: value for key, value, _ in overrides.parse(sel)}
        job = f"dvf plot {dataset} {var or ''} {sorted(picks.items())}"
        path = outputs.check_path(out, "-o", inputs=[dataset])
        if path.exists() and not overwrite and _png_description(path) != job:
            raise InputError("-o", f"{path} exists and is not this plot: give another name, "
                             "or --overwrite to replace it")
        try:
            ds = xr.open_dataset(dataset)
        except OSError as err:
            raise InputError(str(dataset), f"cannot read as netCDF: {err}") from None
        except ValueError:  # xarray found no engine that reads it
            raise InputError(str(dataset), "cannot read as netCDF: not a netCDF file") from None
        with ds:
            fig, _ = plot.figure(ds.load(), var, picks)
    except InputError as err:
        fail_input(err)
    from .. import __version__

    fig.savefig(path, dpi=110, metadata={"Software": f"dvf {__version__}", "Description": job})
    click.echo(str(path))


def _png_description(path):
    """The Description a PNG of dvf plot carries (None for any other file)."""
    try:
        from PIL import Image

        with Image.open(path) as image:
            return image.text.get("Description")
    except Exception:  # not a PNG that PIL reads: not dvf's plot
        return None
