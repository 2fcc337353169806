"""Compiled kernels that compile (and import numba) on first call, not on import.

``from numba import njit`` at module level costs about 0.3 s of start-up (numba and llvmlite)
in every command that imports the module, also in those that never run the kernel
(``explorer evaluate``, ``explorer catalog``). :func:`lazy_njit` is ``numba.njit`` applied on the
kernel's first call; the compiled code and numba's on-disk cache are the same.
"""

from __future__ import annotations

import functools

__all__ = ["lazy_njit"]


class LazyKernel:
    """A function compiled by ``numba.njit(**options)`` the first time it is called."""

    def __init__(self, py_func, options: dict):
        self.py_func = py_func
        self.options = options
        self._compiled = None
        functools.update_wrapper(self, py_func)

    @property
    def compiled(self):
        """The numba dispatcher (compiles, or loads from numba's cache, on first access)."""
        if self._compiled is None:
            import numba  # deferred: numba and llvmlite take about 0.3 s to import

            self._compiled = numba.njit(**self.options)(self.py_func)
        return self._compiled

    def __call__(self, *args):
        return self.compiled(*args)


def lazy_njit(**options):
    """Decorator: ``@lazy_njit(cache=True)`` is ``@numba.njit(cache=True)`` compiled on first call.
    A lazy kernel cannot be called from another compiled kernel (use ``.compiled`` there)."""
    return lambda py_func: LazyKernel(py_func, options)
