"""Cross-correlation of segment renders, read only inside a ±max-drift window.

Each segment is rendered once on a common zero-padded grid and Fourier
transformed once; a pair's correlation is the inverse transform of the product
of two stored spectra, of which only the ``(2W+1)^2`` window around zero lag is
kept.  Pairs are processed in batches so the inverse FFTs use every core.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy import fft

from smlm_drift.estimators.common.grid import histogram_grid, make_grid
from smlm_drift.estimators.common.peaks import gaussian_vertex
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.common.threads import worker_threads

__all__ = ["SegmentSpectra", "render_spectra", "pair_shifts", "refine_peaks", "peak_significance", "PairShifts"]

#: Peak height over the window's background, in units of the window's robust spread, below which a
#: correlation has no usable peak (it is rejected, never read as a zero shift).
MIN_PEAK_SIGNIFICANCE = 4.0
#: Bytes of correlation planes computed at once (bounds memory, keeps batches big enough for threads).
BATCH_BYTES = 64 * 2**20


@dataclass(frozen=True, eq=False)
class SegmentSpectra:
    """Fourier transforms of the renders of all segments on one grid."""

    spectra: np.ndarray  # (n_segments, ny, nx // 2 + 1) complex64
    shape: tuple[int, int]  # (ny, nx) of the padded render
    pixel_nm: float
    origin_nm: tuple[float, float]  # (x0, y0)


def render_spectra(
    positions_nm: np.ndarray,
    segment: np.ndarray,
    n_segments: int,
    *,
    pixel_nm: float,
    blur_nm: float,
    pad_nm: float,
    checkpoint: Callable[[int, int], None] | None = None,
) -> SegmentSpectra:
    """Render every segment as a 2D histogram on a common grid and transform it.

    The grid covers the bounding box of all localizations plus `pad_nm` of
    zeros on every side, so lags within ``±pad_nm`` do not wrap.  The Gaussian
    blur (std `blur_nm`) is applied as a factor on the spectra.  `checkpoint(done, n_segments)` is called
    after each segment (raise from it to cancel).
    """
    grid = make_grid(positions_nm, pixel_nm=pixel_nm, pad_nm=pad_nm, fft_sizes=True)
    ny, nx = grid.shape
    spectra = np.empty((n_segments, ny, nx // 2 + 1), dtype=np.complex64)
    fy = fft.fftfreq(ny)[:, None]
    fx = fft.rfftfreq(nx)[None, :]
    sigma_px = blur_nm / pixel_nm
    gauss = np.exp(-2 * np.pi**2 * sigma_px**2 * (fx**2 + fy**2)).astype(np.float32)
    order = np.argsort(segment, kind="stable")
    starts = np.searchsorted(segment[order], np.arange(n_segments + 1))
    # x, y sorted by segment once, axis by axis (a row gather per segment from column-major positions: the
    # two renders of smss-bayes' pre-estimate on 9 M localizations took 0.19 instead of 0.31 s)
    by_segment = np.empty((len(order), 2), order="F")
    for j in range(2):
        np.take(positions_nm[:, j], order, out=by_segment[:, j], mode="clip")  # "raise" would buffer `out`
    for s in range(n_segments):
        image = histogram_grid(by_segment[starts[s] : starts[s + 1]], grid).astype(np.float32)
        spectra[s] = fft.rfft2(image, workers=worker_threads()) * gauss
        if checkpoint is not None:
            checkpoint(s + 1, n_segments)
    return SegmentSpectra(spectra=spectra, shape=(ny, nx), pixel_nm=float(pixel_nm), origin_nm=(grid.x0, grid.y0))


def refine_peaks(windows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sub-pixel maxima of a stack of correlation windows, shape (n, h, w).

    Gaussian (log-parabola) fit through the peak and its neighbours per axis
    when all are positive, plain parabola otherwise.  Returns ``(dy, dx, inside)``
    in pixels relative to the window centre; ``inside`` is False when the
    maximum lies on the window's edge (the true peak may be outside).
    """
    n, h, w = windows.shape
    if h < 3 or w < 3:  # a degenerate window (a field of a few pixels): no peak can be refined or trusted
        return np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    flat = windows.reshape(n, -1).argmax(axis=1)
    py, px = np.divmod(flat, w)
    inside = (py > 0) & (py < h - 1) & (px > 0) & (px < w - 1)
    qy, qx = np.clip(py, 1, h - 2), np.clip(px, 1, w - 2)
    k = np.arange(n)
    dy = gaussian_vertex(windows[k, qy - 1, px], windows[k, qy, px], windows[k, qy + 1, px])
    dx = gaussian_vertex(windows[k, py, qx - 1], windows[k, py, qx], windows[k, py, qx + 1])
    dy = np.where(inside, dy, 0.0)
    dx = np.where(inside, dx, 0.0)
    return py - h // 2 + dy, px - w // 2 + dx, inside


def peak_significance(windows: np.ndarray) -> np.ndarray:
    """Height of each window's maximum over its median, in robust standard deviations."""
    flat = windows.reshape(len(windows), -1)
    background = np.median(flat, axis=1)
    spread = np.median(np.abs(flat - background[:, None]), axis=1) * 1.4826 + 1e-12
    return (flat.max(axis=1) - background) / spread


@dataclass(frozen=True, eq=False)
class PairShifts:
    """Measured shifts ``r_ij ≈ d_j - d_i`` (nm) of segment pairs."""

    pairs: np.ndarray  # (n_pairs, 2) int
    shifts_nm: np.ndarray  # (n_pairs, 2) x, y
    valid: np.ndarray  # (n_pairs,) bool: a usable peak inside the window
    at_edge: np.ndarray  # (n_pairs,) bool: maximum on the window edge
    significance: np.ndarray  # (n_pairs,) peak height over background / spread


def pair_shifts(
    spectra: SegmentSpectra,
    pairs: np.ndarray,
    *,
    window_nm: float,
    progress: Progress = None,
    phase: str = "correlating segment pairs",
) -> PairShifts:
    """Correlate the segment pairs and read their shift inside ``±window_nm``.

    Pairs sharing their first segment are batched: one broadcast product with
    the conjugate spectrum, one multi-threaded inverse FFT of the batch.
    """
    ny, nx = spectra.shape
    w = max(int(np.ceil(window_nm / spectra.pixel_nm)), 2)
    w = max(min(w, ny // 2 - 1, nx // 2 - 1), 0)
    rows = np.arange(-w, w + 1) % ny
    cols = np.arange(-w, w + 1) % nx
    n_pairs = len(pairs)
    windows = np.empty((n_pairs, 2 * w + 1, 2 * w + 1), dtype=np.float32)
    significance = np.empty(n_pairs)
    batch = max(1, int(BATCH_BYTES // (ny * nx * 4 * 3)))
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    jobs = []
    for first in np.unique(pairs[:, 0]):
        members = order[pairs[order, 0] == first]
        jobs.extend((int(first), members[k : k + batch]) for k in range(0, len(members), batch))

    def run(job: tuple[int, np.ndarray]) -> int:
        first, chunk = job
        product = spectra.spectra[pairs[chunk, 1]]
        product *= np.conj(spectra.spectra[first])
        # inverse transform along y, keep only the window's rows, then along x: about half the work of a
        # full inverse 2D FFT, since the second pass runs on 2w+1 rows instead of ny
        rows_only = fft.ifft(product, axis=1)[:, rows]
        windows[chunk] = fft.irfft(rows_only, n=nx, axis=2)[:, :, cols]
        # per batch, in the workers: the medians of all windows at once took 0.15-0.3 s after the last
        # checkpoint on the thesis preset (a cancel waited that long)
        significance[chunk] = peak_significance(windows[chunk])
        return len(chunk)

    # numpy and pocketfft release the GIL on large arrays: one thread per core runs whole batches; a cancel
    # (an exception from the progress callback) drops the batches not started yet
    done = 0
    report(progress, 0, n_pairs, phase)
    pool = ThreadPoolExecutor(max_workers=worker_threads())
    try:
        for future in [pool.submit(run, job) for job in jobs]:
            done += future.result()
            report(progress, done, n_pairs, phase)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    dy, dx, inside = refine_peaks(windows)
    peak = windows.reshape(n_pairs, -1).max(axis=1)
    shifts = np.column_stack([dx, dy]) * spectra.pixel_nm
    valid = inside & (significance >= MIN_PEAK_SIGNIFICANCE) & (peak > 0)
    return PairShifts(pairs=pairs, shifts_nm=shifts, valid=valid, at_edge=~inside, significance=significance)
