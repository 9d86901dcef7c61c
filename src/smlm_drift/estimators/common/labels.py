"""Integer labels renumbered densely (``np.unique(labels, return_inverse=True)[1]`` in linear time), counted, and
sorted stably."""

from __future__ import annotations

import numpy as np

__all__ = ["dense_labels", "count_distinct", "sort_keys"]


def dense_labels(labels: np.ndarray, *, n_values: int | None = None) -> np.ndarray:
    """Each label's rank among the distinct labels (0, 1, ...; the order of the values kept), for
    non-negative integer `labels` below `n_values` (default: their maximum + 1).

    The same as ``np.unique(labels, return_inverse=True)[1]`` without its sort: on the 9 M labels of
    plss-tracks' groups ~0.02 s instead of ~0.15 s.
    """
    labels = np.asarray(labels, dtype=np.int64)
    if len(labels) == 0:
        return labels.copy()
    size = int(labels.max()) + 1 if n_values is None else int(n_values)
    present = np.zeros(size, dtype=bool)
    present[labels] = True
    rank = np.cumsum(present)
    rank -= 1  # in place: one 9 M temporary fewer
    return rank[labels]


def count_distinct(labels: np.ndarray, *, n_values: int | None = None) -> int:
    """Number of distinct non-negative integer `labels` (below `n_values`, default their maximum + 1)."""
    labels = np.asarray(labels, dtype=np.int64)
    if len(labels) == 0:
        return 0
    size = int(labels.max()) + 1 if n_values is None else int(n_values)
    present = np.zeros(size, dtype=bool)
    present[labels] = True
    return int(np.count_nonzero(present))


def sort_keys(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A stable sort of non-negative integer `keys` (n,): ``(order, keys[order])``, both int64, with
    ``order`` the same as ``np.argsort(keys, kind="stable")`` (equal keys in row order).

    Each key and its row are packed into one int64 and sorted by value, which numpy does several times
    faster than a stable ``argsort`` (9 M keys: 0.2 s against 1.0-1.7 s in random order, 0.07 s against
    0.24 s for blinking events); ``argsort`` when the two do not fit in 63 bits.
    """
    keys = np.asarray(keys, dtype=np.int64)
    bits = max(int(len(keys) - 1).bit_length(), 1)
    if len(keys) == 0 or int(keys.max()) >= 2 ** (62 - bits):
        order = np.argsort(keys, kind="stable")
        return order, keys[order]
    packed = (keys << bits) | np.arange(len(keys), dtype=np.int64)
    packed.sort()
    order = packed & ((1 << bits) - 1)
    packed >>= bits
    return order, packed
