"""numba compilation with an on-disk cache when a folder can hold it, without one otherwise.

``numba.njit(cache=True)`` raises ``RuntimeError("cannot cache function ...: no
locator available ...")`` at import when neither the package's ``__pycache__``
nor the user cache folder (``NUMBA_CACHE_DIR``, ``~/.cache``) is writable - a
read-only install with no home folder, e.g. in a container.  :func:`njit_cached`
falls back to compiling in memory (the first call of each process compiles
again) and says once how to keep the cache.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["njit_cached"]

F = TypeVar("F", bound=Callable[..., Any])

#: The part of numba's message that means no cache folder is writable.
_NO_LOCATOR = "no locator available"


def njit_cached(**options: Any) -> Callable[[F], F]:
    """Decorator: ``numba.njit(cache=True, **options)``, or ``numba.njit(**options)`` when caching is impossible.

    Examples
    --------
    >>> @njit_cached(parallel=True)           # doctest: +SKIP
    ... def kernel(x): ...
    """

    def decorate(func: F) -> F:
        from numba import njit

        try:
            return njit(cache=True, **options)(func)
        except RuntimeError as exc:
            if _NO_LOCATOR not in str(exc):
                raise
            warnings.warn(
                "compiled numba code cannot be cached (no writable __pycache__ or user cache folder), so it is "
                "compiled again in each process; set NUMBA_CACHE_DIR to a writable folder to keep it",
                RuntimeWarning,
                stacklevel=1,  # one location for every kernel: the default filter shows it once per process
            )
            return njit(**options)(func)

    return decorate
