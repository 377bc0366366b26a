"""``python -m dvf.cli``: the ``dvf`` command."""

from . import entry

entry()
