"""school: fish schools with real swimming bodies (Gates 2001)."""

__version__ = "0.1.0"
