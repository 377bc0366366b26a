"""Rerun the work-precision benchmark and write its report (error against run time).

    python scripts/work_precision.py [-o work-precision] [--limit 60] [--quick]

The same as ``dvf bench work-precision``: every solver on the benchmark scenes of
:mod:`dvf.bench.workprec` against the exact solution, the prox step against Condat's
TV denoising (install the peers with ``pip install -e '.[bench]'``), a
netCDF dataset, a log-log figure and ``report.md``.
"""

import sys

from dvf.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "work-precision", *sys.argv[1:]]))
