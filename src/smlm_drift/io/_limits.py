"""Sizes a file declares, checked before anything is read: a few KB must not allocate gigabytes.

A compressed container (``.smlm`` zip, HDF5 with gzip) states how large its
tables are; a damaged or malicious file can state far more than it stores
(unwritten HDF5 chunks, a zip entry that inflates to gigabytes).  Readers call
:func:`check_declared_bytes` with the declared size, rows and stored size before
reading (a read needs several times the declared bytes: :func:`read_bytes_needed`), and read zip entries only
up to the size the manifest implies.
"""

from __future__ import annotations

import os

from smlm_drift.errors import LocalizationFileError

__all__ = ["available_memory_bytes", "check_declared_bytes", "read_bytes_needed", "MAX_INFLATION", "CHECK_FROM_BYTES",
           "READ_COPIES", "READ_BYTES_PER_ROW"]

#: Largest ratio of declared to stored bytes accepted for a whole table.  Real files measured:
#: Picasso 1.0 (uncompressed), SMAP v7.3 1.9 (gzip; constant columns alone up to ~180).
MAX_INFLATION = 100.0
#: Tables declaring less than this are read without the inflation check.
CHECK_FROM_BYTES = 64 * 2**20
#: Copies of the declared bytes alive at once while a table is read, converted and checked.
READ_COPIES = 3
#: Bytes per row a read needs whatever the file's layout: the table's own int64 frames and float64 positions,
#: the checks' masks and sort order.  Measured peak (VmPeak) of reading 2-6 M rows: Picasso with 8-byte rows
#: 114-121 B/row, 20-byte rows 139, 44-byte rows (11 columns) 203; SMAP 12-byte rows 147, 24-byte rows 167 --
#: all below ``READ_COPIES * row bytes + READ_BYTES_PER_ROW``.
READ_BYTES_PER_ROW = 120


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


def read_bytes_needed(declared: int, *, rows: int) -> int:
    """Peak bytes reading a table of `rows` rows declaring `declared` bytes takes (an upper estimate):
    ``READ_COPIES * declared + READ_BYTES_PER_ROW * rows``."""
    return READ_COPIES * int(declared) + READ_BYTES_PER_ROW * int(rows)


def check_declared_bytes(declared: int, *, rows: int, stored: int | None, path: str, what: str) -> None:
    """Refuse a table whose declared size is far beyond what the file stores, or that cannot be read in the
    memory still free.

    A narrow table costs far more than its bytes to read (8-byte rows take ~115 bytes each once the
    table is built and checked), so the check is on :func:`read_bytes_needed`, not on `declared` alone.

    Parameters
    ----------
    declared : int
        Bytes the table will take once read (rows x row size).
    rows : int
        Rows the table declares.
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
    needed = read_bytes_needed(declared, rows=rows)
    if free is not None and needed > free:
        raise LocalizationFileError(
            f"{path!r}: {what} declares {_size(declared)}, and reading it needs about {_size(needed)}, but only "
            f"{_size(free)} of memory are free; free memory, or split the file"
        )
