"""Gaussian smoothing of 2D images on every worker thread, with the numbers of ``scipy.ndimage.gaussian_filter``.

``gaussian_filter`` runs one 1D pass per axis, each line on its own, in one thread.  Here each pass is cut into
strips across the lines it filters (columns for the pass along y, rows for the pass along x), one per worker
thread, the calling one included (``scipy.ndimage`` releases the GIL): every line is filtered by the same code
with the same kernel, so the result is bit-for-bit the same.  Measured on the thesis preset's fine SMSS grid (1797 x 1795 px, sigma 1.5 px,
2 cores, 30 calls alternating with scipy's): median 64 -> 42 ms, best 43 -> 35 ms (the passes are bound by memory
bandwidth more than by arithmetic).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy import ndimage

from smlm_drift.estimators.common.threads import worker_threads

__all__ = ["gaussian_filter_2d", "MIN_SPLIT_PIXELS"]

#: Images smaller than this are filtered in the calling thread (the strips would cost more to hand out).
MIN_SPLIT_PIXELS = 250_000


def gaussian_filter_2d(image: np.ndarray, sigma_px: float, *, truncate: float = 4.0) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(image, sigma_px, mode="constant", truncate=truncate)`` of a 2D image, each
    1D pass split over the worker threads (:func:`~smlm_drift.estimators.common.threads.worker_threads`).

    Parameters
    ----------
    image : ndarray of shape (ny, nx)
        Not modified.
    sigma_px : float
        Standard deviation of the Gaussian, pixels, both axes.
    truncate : float
        The kernel's half-width in standard deviations, as in scipy.

    Returns
    -------
    ndarray of shape (ny, nx)
        The smoothed image, of the input's dtype (zero outside the image).
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f"gaussian_filter_2d needs a 2D image, got shape {image.shape}")
    threads = min(worker_threads(), *image.shape)
    if threads < 2 or image.size < MIN_SPLIT_PIXELS:
        return ndimage.gaussian_filter(image, sigma_px, mode="constant", truncate=truncate)
    along_y = np.empty_like(image)
    out = np.empty_like(image)
    cols = np.linspace(0, image.shape[1], threads + 1).astype(int)
    rows = np.linspace(0, image.shape[0], threads + 1).astype(int)

    def pass_y(i: int) -> None:
        strip = slice(cols[i], cols[i + 1])
        ndimage.gaussian_filter1d(image[:, strip], sigma_px, axis=0, output=along_y[:, strip], mode="constant",
                                  truncate=truncate)

    def pass_x(i: int) -> None:
        strip = slice(rows[i], rows[i + 1])
        ndimage.gaussian_filter1d(along_y[strip], sigma_px, axis=1, output=out[strip], mode="constant",
                                  truncate=truncate)

    with ThreadPoolExecutor(threads - 1) as pool:
        for one_pass in (pass_y, pass_x):  # the calling thread filters the first strip itself
            others = [pool.submit(one_pass, i) for i in range(1, threads)]
            one_pass(0)
            for strip in others:
                strip.result()  # raises a strip's error here
    return out
