"""The version of vsmpc: the one place it is written (pyproject.toml and :data:`vsmpc.__version__` read it)."""

__version__ = "0.2.0"
