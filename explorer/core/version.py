"""The package version (one place: the cache keys and ``explorer.__version__`` read it)."""

__version__ = "0.1.0"
