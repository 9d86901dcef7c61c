"""Sizes a file declares, checked before anything is read: a few KB must not allocate gigabytes.

A compressed container (``.smlm`` zip, HDF5 with gzip) states how large its
tables are; a damaged or malicious file can state far more than it stores
(unwritten HDF5 chunks, a zip entry that inflates to gigabytes).  Readers call
:func:`check_declared_bytes` with the declared and the stored size before
reading, and read zip entries only up to the size the manifest implies.
"""

from __future__ import annotations

import os

from smlm_drift.errors import LocalizationFileError

__all__ = ["available_memory_bytes", "check_declared_bytes", "MAX_INFLATION", "CHECK_FROM_BYTES", "MEMORY_SHARE"]

#: Largest ratio of declared to stored bytes accepted for a whole table.  Real files measured:
#: Picasso 1.0 (uncompressed), SMAP v7.3 1.9 (gzip; constant columns alone up to ~180).
MAX_INFLATION = 100.0
#: Tables declaring less than this are read without the inflation check.
CHECK_FROM_BYTES = 64 * 2**20
#: Share of the memory still available that one table may declare (it is copied a few times while the
#: table is built and checked).
MEMORY_SHARE = 0.25


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_available() -> int | None:
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current", encoding="ascii") as fh:
            return int(limit) - int(fh.read().strip())
    except (OSError, ValueError):
        return None


def _address_space_available() -> int | None:
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft == resource.RLIM_INFINITY:
            return None
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return soft - int(line.split()[1]) * 1024
    except (ImportError, OSError, ValueError, IndexError):
        pass
    return None


def available_memory_bytes() -> int | None:
    """Bytes this process can still allocate: the least of free memory, the cgroup limit and the
    address-space limit (``ulimit -v``); None when none of them is known."""
    values = [v for v in (_meminfo_available(), _cgroup_available(), _address_space_available()) if v is not None]
    return max(min(values), 0) if values else None


def _size(n: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"  # pragma: no cover


def check_declared_bytes(declared: int, *, stored: int | None, path: str, what: str) -> None:
    """Refuse a table whose declared size is far beyond what the file stores, or beyond free memory.

    Parameters
    ----------
    declared : int
        Bytes the table will take once read (rows x row size).
    stored : int or None
        Bytes the file actually holds for it (compressed size), when known.
    path : str
        The file, for the message.
    what : str
        What declares the size (``"dataset 'locs' (400,000,000 rows)"``), for the message.

    Raises
    ------
    LocalizationFileError
    """
    if stored is not None and declared > CHECK_FROM_BYTES and declared > MAX_INFLATION * max(stored, 1):
        raise LocalizationFileError(
            f"{path!r}: {what} declares {_size(declared)} but the file stores only {_size(stored)} of it; the file "
            "is damaged (data never written) or built to exhaust memory, so it is not read"
        )
    free = available_memory_bytes()
    if free is not None and declared > MEMORY_SHARE * free:
        raise LocalizationFileError(
            f"{path!r}: {what} needs {_size(declared)} to read, but only {_size(free)} of memory are free; "
            "free memory, or split the file"
        )
