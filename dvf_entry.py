"""The ``dvf`` console script.

It lives outside the ``dvf`` package so that a Ctrl-C while the package imports
(numpy, numba, xarray: about a second) ends in one line and exit 130 like any
other, not in a traceback.
"""

import sys


def main():
    try:
        from dvf.cli import entry
    except KeyboardInterrupt:
        sys.stderr.write("\ndvf: interrupted while starting; nothing written\n")
        sys.stderr.flush()
        raise SystemExit(130) from None
    entry()


if __name__ == "__main__":
    main()
