"""``dvf run`` (one scene, one member) and ``dvf demo`` (the default job)."""

import click

from ..errors import InputError, RunError
from .app import main
from .progress import compiling_note
from .common import (OVERWRITE, QUIET, Progress, RunBar, command_history, exit_now, fail_input,
                     fail_run, info)


#: outputs larger than this (bytes, before compression) say so before they are written
WRITE_NOTE_BYTES = 50e6


class _SolversListed(click.Command):
    """A command whose help ends with the registered solvers, each in one line (read
    when the help is shown, so that the command line itself does not load them)."""

    def format_epilog(self, ctx, formatter):
        from ..solvers import SOLVERS

        with formatter.section("Solvers ([run] solver)"):
            formatter.write_dl([(name, SOLVERS[name].description) for name in SOLVERS])


@main.command(cls=_SolversListed)
@click.argument("scene_file", type=click.Path(dir_okay=False))
@click.argument("overrides", nargs=-1, metavar="[KEY=VALUE]...")
@click.option("-o", "--output", required=True, type=click.Path(), help="netCDF file to write.")
@click.option("--member", default=0, show_default=True,
              type=click.IntRange(min=0, max=2**62),
              help="Member of the profile's random stream to run.")
@click.option("--seed", default=None, type=click.IntRange(min=0, max=2**63 - 1),
              help="Master seed (default: the profile's seed key).")
@click.option("--velocity/--no-velocity", default=True, show_default=True,
              help="Keep velocity(t, layer).")
@click.option("--events/--no-events", default=True, show_default=True,
              help="Keep the event log.")
@click.option("--forces/--no-forces", default=False, show_default=True,
              help="Keep interface_force(t, interface).")
@OVERWRITE
@click.option("-q", "--quiet", is_flag=True, help="No progress bar or summary.")
def run(scene_file, overrides, output, member, seed, velocity, events, forces, overwrite,
        quiet):
    """Run SCENE_FILE (TOML) and write the dataset to OUTPUT.

    KEY=VALUE words set keys of the scene as the file would (mu_d=0.35,
    profile.kind=random_walk, run.t_end=10); the dataset's scene and history say so."""
    from .. import api, outputs, store
    from .. import overrides as override
    from ..scene import Scene, read_toml

    try:
        scene = Scene.from_dict(override.apply(read_toml(scene_file), override.parse(overrides)))
        used_seed = scene.profile.get("seed", 0) if seed is None else seed

        def same_run(attrs, names):  # this scene, member, seed, kept variables and code
            return (attrs.get("scene_sha256") == scene.digest()
                    and attrs.get("member") == member and attrs.get("seed") == used_seed
                    and attrs.get("dvf_code_sha256") == store.code_digest()
                    and ("velocity" in names) == velocity
                    and ("interface_force" in names) == forces)

        path = outputs.claim(output, same_run, inputs=[scene_file], overwrite=overwrite)
    except InputError as err:
        fail_input(err)
    note = compiling_note([scene.solver])
    if note:
        info(quiet)(note)
    store.load_dataset_modules()
    progress = None if quiet else Progress(1)
    try:
        ds = api.simulate(scene, member=member, seed=seed, velocity=velocity, forces=forces,
                          events=events, progress=progress, history=command_history())
    except RunError as err:
        fail_run(err)
    except InputError as err:  # found once the profile exists: overflowing initial
        fail_input(err)       # velocities, or a solver limit (regularized eps)
    except KeyboardInterrupt:
        if progress is not None:
            progress.close(finished=False)
        exit_now(130, "\ndvf: interrupted; nothing written")
    if progress is not None:
        progress.close()
    size = sum(v.nbytes for v in ds.variables.values())
    if size > WRITE_NOTE_BYTES:
        info(quiet)(f"dvf: writing {path} ({size / 1e6:.0f} MB before compression)")
    store.write_netcdf(ds, path)
    if not quiet:
        ct = ds.attrs["convergence_time"]
        from ..solvers import WORK_COUNTERS, get

        what = WORK_COUNTERS[get(scene.solver).work]
        click.echo(f"{path}: {scene.layers} layers, {ds.attrs['event_count']} {what}, "
                   f"convergence_time = {ct:.6g} s, ambiguous_onsets = "
                   f"{ds.attrs['ambiguous_onsets']}", err=True)
    click.echo(str(path))  # the result, on stdout, as every command's (-q keeps it)


@main.command()
@click.option("-o", "--output", default="dvf-demo", show_default=True, type=click.Path(),
              help="Folder for the sweep, its fits and the report.")
@click.option("--members", default=100, show_default=True, type=click.IntRange(min=2),
              help="Members per grid point.")
@click.option("--layers", default=3000, show_default=True, type=click.IntRange(min=10),
              help="Largest layer count (the grid has N/10, N/3 and N).")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(min=1),
              help="Worker processes of the local dask cluster.")
@OVERWRITE
@QUIET
def demo(output, members, layers, workers, overwrite, quiet):
    """The default job: a small built-in sweep, its fit and its Markdown report."""
    from ..study import demo as demo_mod

    try:
        folder = demo_mod.prepare(output, overwrite)
    except InputError as err:
        fail_input(err)
    note = compiling_note(["event"])
    if note:
        info(quiet)(note)
    with RunBar("demo sweep", quiet=quiet) as progress:
        report = demo_mod.run(folder, members=members, layers=layers, history=command_history(),
                              echo=info(quiet), workers=workers,
                              progress=progress, note=progress.note)
    click.echo(str(report))


