"""The version of dvf (one place: the package, its datasets and the CLI read it here)."""

__version__ = "0.1.0"
