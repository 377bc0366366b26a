"""The ``dvf`` command group and the console script's entry (Ctrl-C at any phase is one
line and exit 130)."""

import sys

import click

from .._version import __version__
from .common import INTERRUPTED, exit_now

def entry():
    """The console script (``dvf``): :func:`main`, with Ctrl-C at any phase one line and
    exit 130 (click would print ``Aborted!`` and exit 1)."""
    try:
        code = main.main(standalone_mode=False)
    except click.exceptions.Abort:  # click's form of a KeyboardInterrupt
        exit_now(130, "\n" + INTERRUPTED)
    except KeyboardInterrupt:
        exit_now(130, "\n" + INTERRUPTED)
    except click.exceptions.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    sys.exit(code if isinstance(code, int) else 0)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dvf")
def main():
    """Exact simulation of da Vinci fluids: layers coupled by Coulomb friction."""
