"""The ``dvf`` command line (click), a module per group of commands.

Exit codes (``docs/formats.md``): 0 success; 2 bad input, reported as one line
naming the key or file, with nothing written; 1 a failure of the run itself; 130
Ctrl-C. :mod:`.app` holds the command group and the console script's entry,
:mod:`.common` what every command shares (history lines, output checks, progress,
the exit on Ctrl-C); :mod:`.runs` (``run``, ``demo``), :mod:`.sweeps` (``sweep``,
``status``), :mod:`.fits` (``fit``, ``report``), :mod:`.start` (``new``, ``plot``) and
:mod:`.tools` (``check``, ``bench``) add the commands to the group.
"""

from . import fits, runs, start, sweeps, tools  # each adds its commands to main
from .app import entry, main
from .common import Progress, command_history
from .fits import fits_name

__all__ = ["entry", "main", "Progress", "command_history", "fits_name", "fits", "runs",
           "start", "sweeps", "tools"]
