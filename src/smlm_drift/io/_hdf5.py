"""Reading HDF5 datasets of a localization table, with their declared size checked first."""

from __future__ import annotations

import math
from collections.abc import Sequence

import h5py
import numpy as np

from smlm_drift.io._limits import check_declared_bytes

__all__ = ["declared_bytes", "read_datasets"]


def declared_bytes(dataset: h5py.Dataset) -> int:
    """Bytes `dataset` takes once read (0 for a null dataspace)."""
    shape = dataset.shape
    if shape is None:
        return 0
    return math.prod(int(n) for n in shape) * int(dataset.dtype.itemsize)


def read_datasets(datasets: Sequence[h5py.Dataset], *, path: str, what: str) -> list[np.ndarray]:
    """Read the datasets of one table, after checking what they declare against what the file stores.

    Raises
    ------
    LocalizationFileError
        The datasets declare far more than the file stores, or more than free memory.
    """
    declared = sum(declared_bytes(d) for d in datasets)
    stored = sum(int(d.id.get_storage_size()) for d in datasets)
    rows = max((max(int(n) for n in d.shape) for d in datasets if d.shape), default=0)  # SMAP stores (1, n)
    check_declared_bytes(declared, rows=rows, stored=stored, path=path, what=what)
    return [d[...] for d in datasets]
