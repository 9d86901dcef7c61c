"""Freed memory reused during an estimate, instead of fresh pages the kernel must zero (glibc Linux only).

An estimate on millions of localizations makes and drops many temporaries of tens of MB.  glibc hands every
allocation above its mmap threshold (at most 32 MB) a fresh mapping and unmaps it when it is freed, and
numpy asks for transparent huge pages on each large array; so every temporary is faulted in again and the
kernel zeroes (and, for huge pages, compacts) its memory.  On the 9 M-localization DNA-PAINT-like set that
was 4-15 s of system time per estimate (benchmarks/heap_reuse.py).  :func:`reused_heap` keeps the
allocations on glibc's heap while an estimate runs (``mallopt(M_MMAP_MAX, 0)``, a trim threshold that never
trims), with numpy's huge-page request off, and afterwards restores glibc's default settings and numpy's
previous one and returns the freed memory to the system (``malloc_trim(0)``).

It changes nothing where it cannot be undone exactly or was not asked for:
- only on Linux with glibc (elsewhere a no-op);
- not when the environment sets the same glibc malloc parameters itself (``MALLOC_MMAP_MAX_``,
  ``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_``, ``MALLOC_TOP_PAD_`` or ``glibc.malloc`` tunables in
  ``GLIBC_TUNABLES``): the user's settings stand (so also in Dask's worker processes, and in a process that
  started a Dask cluster with nannies: Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_`` there); numpy's
  huge-page request stays as set when ``NUMPY_MADVISE_HUGEPAGE`` is;
- not when ``SMLM_DRIFT_REUSE_HEAP=0``;
- in a thread other than the main one (napari's workers, Dask's), only for tables of at most
  ``THREAD_MAX_LOCALIZATIONS`` (the caller says how many, `localizations`).  Such a thread allocates from its
  own arena of heaps of at most 64 MB.  Where the per-localization arrays fit in one, the settings save there
  what they save in the main thread: on the thesis preset (100,000 localizations) in a worker thread glibc's
  own settings cost 2.2-3.5 s of system time per estimate, these 0.5-0.6 s (the main thread's: 0.3 s).  Where
  they do not fit, the settings cost more than they save (plss-tracks on 9 M localizations in a thread, two
  runs each: 36.3 and 37.2 s instead of 33.1 and 28.4 s, 16.7-17.1 instead of 10.5-13.8 s of system time).
  The command line, scripts and the local batch's worker processes estimate in the main thread.

The settings are process-wide: nested estimates share one entry, counted, and the last one out restores
them.  Where the heap cannot grow in place (another mapping right after it), glibc maps its next part
elsewhere, and that part is kept and reused all the same.  Results do not depend on any of this (the same
arithmetic on other addresses).  After it, glibc's mmap threshold no longer adapts itself to the sizes freed
(what any ``mallopt`` call does); the threshold and trim settings are glibc's documented static defaults.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading
from collections.abc import Iterator

__all__ = ["reused_heap", "heap_reuse_available", "ENVIRONMENT_SWITCH", "THREAD_MAX_LOCALIZATIONS"]

#: Environment variable: ``0`` leaves the allocator alone.
ENVIRONMENT_SWITCH = "SMLM_DRIFT_REUSE_HEAP"
#: Outside the main thread the heap is reused only for tables of at most this many localizations: an (n, 2)
#: float64 array of them (32 MB) then fits half of a thread's 64 MB heap.
THREAD_MAX_LOCALIZATIONS = 2_000_000

# glibc's mallopt parameters (malloc.h) and their documented defaults
_M_TRIM_THRESHOLD = -1
_M_MMAP_MAX = -4
_DEFAULT_TRIM_THRESHOLD = 128 * 1024
_DEFAULT_MMAP_MAX = 65536
#: A trim threshold no heap reaches: freed memory stays with the process until the end of the estimate.
_NEVER_TRIM = 2**31 - 1

#: glibc's environment variables for the parameters set here: when the user sets one, nothing is changed.
_USER_TUNABLES = ("MALLOC_MMAP_MAX_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")

_lock = threading.Lock()
_depth = 0
_restore_hugepage: bool | None = None


def _libc():
    """glibc's handle, or None (another C library, another system, or switched off)."""
    if not sys.platform.startswith("linux") or os.environ.get(ENVIRONMENT_SWITCH, "1") == "0":
        return None
    if "glibc.malloc" in os.environ.get("GLIBC_TUNABLES", "") or any(k in os.environ for k in _USER_TUNABLES):
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version  # only glibc has it  # noqa: B018
        return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None
    except (OSError, AttributeError):
        return None


def heap_reuse_available() -> bool:
    """Whether :func:`reused_heap` changes the allocator here (glibc Linux, not switched off, no user tunables)."""
    return _libc() is not None


def _numpy_hugepage(enabled: bool) -> bool | None:
    """Set numpy's huge-page request for large arrays; its previous setting, or None where numpy has none or
    the user chose it (``NUMPY_MADVISE_HUGEPAGE``)."""
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return None
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy 1
        from numpy.core import multiarray
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    return None if setter is None else bool(setter(enabled))


@contextlib.contextmanager
def reused_heap(*, localizations: int | None = None) -> Iterator[None]:
    """Within the block, large allocations reuse freed heap memory (see the module's description).

    Parameters
    ----------
    localizations : int, optional
        Size of the table the block estimates on.  Outside the main thread the block changes the allocator only
        when it is given and at most ``THREAD_MAX_LOCALIZATIONS``; elsewhere it is a no-op there.
    """
    global _depth, _restore_hugepage
    libc = _libc()
    in_main = threading.current_thread() is threading.main_thread()
    if libc is None or not (in_main or (localizations is not None and localizations <= THREAD_MAX_LOCALIZATIONS)):
        yield
        return
    with _lock:
        _depth += 1
        if _depth == 1:
            libc.mallopt(_M_MMAP_MAX, 0)
            libc.mallopt(_M_TRIM_THRESHOLD, _NEVER_TRIM)
            _restore_hugepage = _numpy_hugepage(False)
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                libc.mallopt(_M_MMAP_MAX, _DEFAULT_MMAP_MAX)
                libc.mallopt(_M_TRIM_THRESHOLD, _DEFAULT_TRIM_THRESHOLD)
                if _restore_hugepage is not None:
                    _numpy_hugepage(_restore_hugepage)
                libc.malloc_trim(0)
