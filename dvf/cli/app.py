"""The ``dvf`` command group and the console script's entry (Ctrl-C at any phase is one
line and exit 130)."""

import sys

import click

from .._version import __version__
from .common import INTERRUPTED, exit_now

#: click's "no command given: here is the help" (click 8.2 and later; a usage error too)
NO_ARGS = getattr(click.exceptions, "NoArgsIsHelpError", ())


def entry():
    """The console script (``dvf``): :func:`main`, with Ctrl-C at any phase one line and
    exit 130 (click would print ``Aborted!`` and exit 1)."""
    try:
        code = main.main(standalone_mode=False)
    except click.exceptions.Abort:  # click's form of a KeyboardInterrupt
        exit_now(130, "\n" + INTERRUPTED)
    except KeyboardInterrupt:
        exit_now(130, "\n" + INTERRUPTED)
    except click.exceptions.UsageError as err:  # one line, as dvf's own input errors
        if isinstance(err, NO_ARGS):  # a group given no command: its help, as click shows it
            err.show()
        else:
            click.echo(f"dvf: error: {usage_line(err)}", err=True)
        sys.exit(err.exit_code)
    except click.exceptions.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    sys.exit(code if isinstance(code, int) else 0)


def usage_line(err):
    """Click's usage error in dvf's one-line form: ``--option: problem`` where an option's
    value is bad, else click's message and where to look (click prints the usage, a
    hint and the message on three lines)."""
    param = getattr(err, "param", None)
    where = err.ctx.command_path if err.ctx is not None else "dvf"
    if isinstance(err, click.BadParameter) and param is not None \
            and not isinstance(err, click.MissingParameter):
        option = param.param_type_name == "option"
        return f"{param.opts[0] if option else param.human_readable_name}: {err.message}"
    return f"{err.format_message()} ({where} -h for help)"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dvf")
def main():
    """Exact simulation of da Vinci fluids: layers coupled by Coulomb friction."""
