"""The ``dvf`` console script.

It lives outside the ``dvf`` package so that a Ctrl-C while the package imports
(numpy, numba, xarray: about a second) ends in one line and exit 130 like any
other, not in a traceback.
"""

import sys


def _stopped():
    sys.stderr.write("\ndvf: interrupted while starting; nothing written\n")
    sys.stderr.flush()
    raise SystemExit(130) from None


def main():
    # a Ctrl-C that lands in a callback of the import system (a module lock's weakref
    # callback) cannot be raised there: Python hands it to sys.unraisablehook, prints it as
    # ignored and goes on importing. It is kept instead, and stops the start once the
    # import ends.
    lost = []

    def unraisable(info):
        if issubclass(info.exc_type, KeyboardInterrupt):
            lost.append(info.exc_type)
        else:
            sys.__unraisablehook__(info)

    sys.unraisablehook = unraisable
    try:
        from dvf.cli import entry
    except KeyboardInterrupt:
        _stopped()
    finally:
        sys.unraisablehook = sys.__unraisablehook__
    if lost:
        _stopped()
    entry()


if __name__ == "__main__":
    main()
