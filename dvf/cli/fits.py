"""``dvf fit`` (a fits dataset and its table) and ``dvf report`` (Markdown and figures)."""

from pathlib import Path

import click

from .._version import __version__
from ..errors import InputError
from .app import main
from .common import OVERWRITE, QUIET, command_history, fail_input, info


def _fit_options(observable, window, confidence, resamples, saturation):
    from ..study import fit as fit_mod

    opts = fit_mod.FitOptions(observable=observable, window=tuple(window) if window else None,
                              confidence=confidence, resamples=resamples,
                              saturation=saturation)
    try:
        opts.check()
    except InputError as err:  # name the option as the user typed it
        raise InputError(f"--{err.key}", err.problem)
    return opts


def fits_name(dataset):
    """The default fits file of a sweep dataset: ``X.nc`` -> ``X.fits.nc``; any other
    name gains ``.fits.nc`` whole (``run.v1`` -> ``run.v1.fits.nc``)."""
    path = Path(dataset)
    stem = path.name[:-3] if path.name.endswith(".nc") else path.name
    return str(path.with_name(stem + ".fits.nc"))


def _open_sweep_dataset(path):
    import xarray as xr

    if not Path(path).is_file():
        raise InputError(str(path), "no such file")
    try:
        with xr.open_dataset(path) as ds:
            ds = ds.load()
    except Exception as err:  # not netCDF, truncated
        raise InputError(str(path), f"cannot be read as netCDF ({type(err).__name__})")
    if "sweep" not in ds.attrs:
        raise InputError(str(path), "is not a dvf sweep dataset (no 'sweep' attribute)")
    if "convergence_time" not in ds or "member" not in ds.dims:
        raise InputError(str(path), "is not a dvf sweep dataset (no members: a fits file? "
                         "give the sweep's own dataset)")
    return ds


def _fit_click_options(fn):
    from ..study.fit import LENGTHS

    fn = click.option("--saturation", default=0.25, show_default=True,
                      type=click.FloatRange(0, 1, min_open=True),
                      help="Windows end where the mean length passes this fraction of "
                      "the layer count.")(fn)
    fn = click.option("--resamples", default=2000, show_default=True,
                      type=click.IntRange(min=100), help="Bootstrap resamples.")(fn)
    fn = click.option("--confidence", default=0.95, show_default=True,
                      type=click.FloatRange(0, 1, min_open=True, max_open=True),
                      help="Level of every interval.")(fn)
    fn = click.option("--window", nargs=2, type=float, default=None, metavar="START END",
                      help="Fit window in seconds (default: found from the data by Lepski's rule).")(fn)
    fn = click.option("--observable", default="extremal_plug_width", show_default=True,
                      type=click.Choice(list(LENGTHS)), help="Length to fit against time.")(fn)
    return fn


@main.command("fit")
@click.argument("dataset", type=click.Path(dir_okay=False))
@click.option("-o", "--output", default=None, type=click.Path(),
              help="Fits dataset to write [default: DATASET with .fits.nc].")
@_fit_click_options
@OVERWRITE
@QUIET
def fit_cmd(dataset, output, observable, window, confidence, resamples, saturation,
            overwrite, quiet):
    """Growth exponents and convergence times of a sweep DATASET, with intervals."""
    from ..study import fit as fit_mod
    from ..study.report import tables as report_tables
    from .. import outputs, store

    out = output or fits_name(dataset)
    try:
        opts = _fit_options(observable, window, confidence, resamples, saturation)
        outputs.check_path(out, "-o", inputs=[dataset])
        ds = _open_sweep_dataset(dataset)

        def same_fit(attrs, names):  # fits of this sweep with these options
            return (attrs.get("sweep_sha256") == ds.attrs.get("sweep_sha256")
                    and attrs.get("options") == fit_mod.options_text(opts)
                    and attrs.get("dvf_version") == __version__)

        path = outputs.claim(out, same_fit, inputs=[dataset], overwrite=overwrite)
    except InputError as err:
        fail_input(err)
    try:
        # refused here: e.g. an observable the sweep did not keep
        fits = fit_mod.fit_dataset(ds, opts, history=command_history(stamped=False))
    except InputError as err:
        fail_input(err)
    store.write_netcdf(fits, path)
    click.echo(report_tables.format_table(fits))
    info(quiet)(f"fits: {path}")


@main.command("report")
@click.argument("dataset", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder for report.md and its figures.")
@click.option("--fits", "fits_path", default=None, type=click.Path(dir_okay=False),
              help="Fits from `dvf fit` [default: fit now with the options below].")
@_fit_click_options
@OVERWRITE
@QUIET
def report_cmd(dataset, output, fits_path, observable, window, confidence, resamples,
               saturation, overwrite, quiet):
    """A Markdown report with PNG figures of a sweep DATASET and its fits."""
    from ..study import fit as fit_mod
    from ..study import report as report_mod

    try:
        opts = _fit_options(observable, window, confidence, resamples, saturation)
        ds = _open_sweep_dataset(dataset)
        fits = None if fits_path is None else report_mod.open_fits(fits_path, ds)
        report_mod.claim_folder(output, ds, inputs=[dataset] + ([fits_path] if fits_path
                                                                 else []),
                                overwrite=overwrite)
        if fits is None:
            fits = fit_mod.fit_dataset(ds, opts)
    except InputError as err:
        fail_input(err)
    path = report_mod.write_report(ds, fits, output, echo=info(quiet))
    click.echo(str(path))
