"""One shape for dvf's registries: solvers, profile kinds, observables, compared solvers.

A :class:`Registry` maps names to entries that each carry ``name`` and a one-line
``description``. Entries are given when the registry is made, or named by module
path (``"package.module:ATTRIBUTE"``) and imported the first time they are asked
for, so that a registry of solvers does not load numba until a solver is used.
Unknown names are refused the same way everywhere (:meth:`Registry.get`), and one
generic test (``tests/test_registries.py``) checks every registry.
"""

import importlib
from collections.abc import Mapping

from .errors import InputError
from .validators import suggestion


class Registry(Mapping):
    """Named entries of one kind (``what``, for messages), in the order given."""

    def __init__(self, what, entries=(), paths=None):
        self.what = what
        self._paths = dict(paths or {})
        self._entries = {}
        for entry in entries:
            if entry.name in self._entries or entry.name in self._paths:
                raise ValueError(f"{what} {entry.name!r} registered twice")
            self._entries[entry.name] = entry
        self._order = tuple(self._entries) + tuple(self._paths)

    def __getitem__(self, name):
        if name not in self._entries:
            path = self._paths[name]  # KeyError for an unknown name, as a mapping does
            module, attribute = path.split(":")
            entry = getattr(importlib.import_module(module), attribute)
            if entry.name != name:
                raise RuntimeError(f"{path} is {self.what} {entry.name!r}, registered as "
                                   f"{name!r}")
            self._entries[name] = entry
        return self._entries[name]

    def __iter__(self):
        return iter(self._order)

    def __len__(self):
        return len(self._order)

    def __contains__(self, name):
        return name in self._order

    def get(self, name, key=None):
        """The entry ``name``; an unknown one is an :class:`~dvf.errors.InputError`
        naming ``key`` (a ValueError without ``key``), with the valid names and the
        closest one."""
        if isinstance(name, str) and name in self._order:
            return self[name]
        message = (f"unknown {self.what} {name!r}{suggestion(name, self._order)}; valid: "
                   f"{', '.join(self._order)}")
        if key is None:
            raise ValueError(message)
        raise InputError(key, message)

    def loaded(self):
        """The entries imported so far (a registry by module path loads on first use)."""
        return {name: self._entries[name] for name in self._order if name in self._entries}

    def describe(self):
        """``name: description`` lines, one an entry (every entry is loaded)."""
        return [f"{name}: {self[name].description}" for name in self._order]
