"""``dvf check`` (the catalogue of stiff and extreme cases) and ``dvf bench``."""

import sys
from pathlib import Path

import click

from ..errors import InputError
from .app import main
from .common import OVERWRITE, QUIET, command_history, fail_input, info


@main.command("check")
@click.option("--quick", is_flag=True, help="Only the cases CI runs (all but N = 10^6).")
@click.option("-o", "--output", default="check.nc", show_default=True, type=click.Path(),
              help="netCDF file for the table.")
@OVERWRITE
@QUIET
def check_cmd(quick, output, overwrite, quiet):
    """Run the catalogue of stiff and extreme cases with every solver; exit 1 on a failure."""
    from ..check import catalogue as check_mod
    from .. import outputs, store

    try:  # an earlier check's table is this job's own
        path = outputs.claim(output, lambda attrs, names: attrs.get("title") == check_mod.TITLE,
                             overwrite=overwrite)
    except InputError as err:
        fail_input(err)
    ds = check_mod.run(quick=quick, echo=info(quiet))
    ds.attrs["history"] = command_history()
    store.write_netcdf(ds, path)
    click.echo(check_mod.table(ds))
    passed, skipped, failed = check_mod.counts(ds)
    click.echo(f"{passed} passed, {skipped} skipped, {failed} failed; table: {path}", err=True)
    if failed:
        sys.exit(1)


@main.group()
def bench():
    """Benchmarks (they print figures; nothing is asserted)."""


@bench.command("event")
@click.option("--members", default=1000, show_default=True, type=click.IntRange(min=1),
              help="Channels of the many-channel batch.")
@click.option("--layers", default=1000, show_default=True, type=click.IntRange(min=2),
              help="Layers of each channel of the batch.")
@click.option("--big", default=1_000_000, show_default=True, type=click.IntRange(min=2),
              help="Layers of the single large channel.")
@click.option("--repeat", default=3, show_default=True, type=click.IntRange(min=1),
              help="Runs of each measurement; the best is reported.")
@click.option("--scaling", is_flag=True,
              help="Instead: ns per event on one channel of 10^3 layers up to --max-layers, "
                   "with the cost of a cache miss at each size and the fitted exponent.")
@click.option("--max-layers", default=10**7, show_default=True,
              type=click.IntRange(min=10**3), help="Largest channel of --scaling.")
def bench_event(members, layers, big, repeat, scaling, max_layers):
    """Events per second per core of the exact solver, and memory per layer."""
    from ..bench import event as bench_mod

    if scaling:
        sizes = [10**k for k in range(3, 11) if 10**k <= max_layers]
        bench_mod.scaling_benchmark(sizes=sizes, repeat=repeat, echo=click.echo)
        return
    bench_mod.event_benchmark(members=members, layers=layers, big=big, repeat=repeat,
                              echo=click.echo)


@bench.command("work-precision")
@click.option("-o", "--output", default="work-precision", show_default=True,
              type=click.Path(file_okay=False), help="Folder for the dataset, figure and table.")
@click.option("--limit", default=60.0, show_default=True, type=click.FloatRange(min=0.1),
              help="Wall-clock seconds allowed to each regularised run.")
@click.option("--repeat", default=3, show_default=True, type=click.IntRange(min=1),
              help="Runs of each measurement; the best is reported.")
@click.option("--quick", is_flag=True, help="Three scenes, a shorter ladder and two prox sizes.")
@OVERWRITE
@QUIET
def bench_work_precision(output, limit, repeat, quick, overwrite, quiet):
    """Error against run time of every solver on fixed scenes, against the exact solution."""
    from .. import outputs, store
    from ..bench import workprec

    folder = Path(output)
    try:  # an earlier benchmark's folder is this job's own (its report says so first)
        outputs.claim_folder(folder, ("work_precision.nc", "work_precision.png", "report.md"),
                             lambda path: outputs.first_line_is(folder / "report.md",
                                                                workprec.REPORT_TITLE),
                             overwrite=overwrite)
    except InputError as err:
        fail_input(err)
    folder.mkdir(parents=True, exist_ok=True)
    ds, condat = workprec.run(limit=limit, repeat=repeat, quick=quick, echo=info(quiet))
    ds.attrs["history"] = command_history()
    store.write_netcdf(ds, folder / "work_precision.nc")
    workprec.figure(ds, folder / "work_precision.png")
    text = workprec.report(ds, condat, limit)
    (folder / "report.md").write_text(text)
    click.echo(text)
