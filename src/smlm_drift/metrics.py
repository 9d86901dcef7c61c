"""Accuracy of a drift estimate, and the Fourier ring correlation resolution."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smlm_drift.drift import DriftResult
from smlm_drift.extent import outlier_warning, robust_extent_nm
from smlm_drift.render import render_histogram
from smlm_drift.table import LocalizationTable

__all__ = ["drift_rmse_nm", "drift_rmse_per_axis_nm", "drift_errors_nm", "FRCCurve", "frc_curve", "FRC_THRESHOLD"]

#: The customary fixed FRC threshold (Nieuwenhuizen et al. 2013).
FRC_THRESHOLD = 1.0 / 7.0
#: Blocks of rows in which :func:`frc_curve` transforms and sums rings, a checkpoint after each (~0.1 s at
#: 4096^2 pixels).
FRC_BLOCKS = 3
#: Checkpoints of :func:`frc_curve`: the extent and split, two renders, two transforms (row blocks and a
#: column pass), the ring sums' blocks.
FRC_STEPS = 3 + 2 * (FRC_BLOCKS + 1) + FRC_BLOCKS


def _as_drift(value: DriftResult | npt.ArrayLike, axes: tuple[str, ...]) -> tuple[np.ndarray | None, np.ndarray]:
    if isinstance(value, DriftResult):
        return value.frames, value.at(value.frames, axes=axes)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    return None, arr[:, : len(axes)]


def drift_errors_nm(
    estimate: DriftResult | npt.ArrayLike,
    truth: DriftResult | npt.ArrayLike,
    *,
    axes: tuple[str, ...] = ("x", "y"),
) -> np.ndarray:
    """Per-frame error of `estimate` against `truth` after removing the mean offset per axis.

    Both may be :class:`DriftResult` (compared on their common frames) or arrays
    of shape (n_frames, n_axes) for the same frames.

    Returns
    -------
    ndarray of shape (n_common_frames, n_axes), nm
    """
    fe, de = _as_drift(estimate, axes)
    ft, dt = _as_drift(truth, axes)
    if fe is not None and ft is not None:
        common, ie, it = np.intersect1d(fe, ft, return_indices=True)
        if len(common) == 0:
            raise ValueError("estimate and truth share no frames")
        de, dt = de[ie], dt[it]
    elif de.shape != dt.shape:
        raise ValueError(f"estimate {de.shape} and truth {dt.shape} must cover the same frames")
    err = de - dt
    return err - err.mean(axis=0)


def drift_rmse_nm(
    estimate: DriftResult | npt.ArrayLike,
    truth: DriftResult | npt.ArrayLike,
    *,
    axes: tuple[str, ...] = ("x", "y"),
) -> float:
    """RMS error of a drift trace in nm (docs/algorithms.md, Conventions).

    The mean difference per axis is removed (a global offset is not
    identifiable), then ``sqrt(mean_k (ex^2 + ey^2) / 2)``: the per-axis RMS
    error over all frames.
    """
    err = drift_errors_nm(estimate, truth, axes=axes)
    return float(np.sqrt(np.mean(err**2)))


def drift_rmse_per_axis_nm(
    estimate: DriftResult | npt.ArrayLike,
    truth: DriftResult | npt.ArrayLike,
    *,
    axes: tuple[str, ...] = ("x", "y", "z"),
) -> dict[str, float]:
    """RMS error (nm) of each axis separately, the mean difference removed per axis (an axis the
    estimate lacks counts as zero drift, so its error is the truth's own RMS)."""
    err = drift_errors_nm(estimate, truth, axes=axes)
    return {name: float(np.sqrt(np.mean(err[:, j] ** 2))) for j, name in enumerate(axes)}


@dataclass(frozen=True, eq=False)
class FRCCurve:
    """Fourier ring correlation of two half data sets.

    Attributes
    ----------
    frequency_per_nm : ndarray, shape (n_rings,)
        Spatial frequency of each ring (1/nm).
    frc : ndarray, shape (n_rings,)
        Correlation per ring.
    resolution_nm : float
        1 / (first frequency where the FRC drops below the threshold); NaN if it never does (:attr:`text`
        says what that means).
    """

    frequency_per_nm: np.ndarray
    frc: np.ndarray
    resolution_nm: float

    @property
    def finest_nm(self) -> float:
        """The finest resolution the renders can show, 1 / their highest ring frequency (nm); NaN without rings."""
        return 1.0 / float(self.frequency_per_nm[-1]) if len(self.frequency_per_nm) else float("nan")

    @property
    def text(self) -> str:
        """The resolution in words: ``"41.3 nm"``, or why there is none (the curve never drops below the
        threshold down to :attr:`finest_nm`: too few or too sparse localizations, such as beads, or structure
        finer than the renders resolve)."""
        if np.isfinite(self.resolution_nm):
            return f"{self.resolution_nm:.1f} nm"
        return (f"not measurable: the FRC never drops below the threshold down to {self.finest_nm:.0f} nm (too few or "
                "too sparse localizations, such as beads or fiducials, or finer than the renders resolve; a smaller "
                "pixel_nm renders finer)")


def frc_curve(
    locs: LocalizationTable,
    *,
    pixel_nm: float = 5.0,
    threshold: float = FRC_THRESHOLD,
    rng: np.random.Generator | int | None = None,
    max_pixels: int = 4096,
    checkpoint: Callable[[int, int], None] | None = None,
    dtype: npt.DTypeLike = np.float32,
) -> FRCCurve:
    """Fourier ring correlation resolution of a localization table.

    The localizations are split at random into two halves, each rendered as a
    histogram with pixel `pixel_nm`; the FRC is the normalised correlation of
    their Fourier transforms over rings of equal frequency.  A better drift
    correction gives a smaller resolution (Nieuwenhuizen et al., Nat. Methods
    2013).

    Parameters
    ----------
    locs : LocalizationTable
    pixel_nm : float
        Render pixel (nm); must be well below the expected resolution.
    threshold : float
        FRC threshold (default 1/7).
    rng : Generator or seed, optional
        Random split.
    max_pixels : int
        Largest side of the rendered images; larger fields use a coarser pixel.
    checkpoint : callable(done, total), optional
        Called after the extent and split, each render, part of a transform and block of ring sums
        (``FRC_STEPS`` in all; raise from it to cancel).
    dtype : float32 or float64
        Precision of the transforms.  Single precision takes about half the time and memory (a 4096 px side:
        ~1.6 s per curve in double precision on 2 cores); the curve differs by less than 1e-4 per ring
        (``tests/test_metrics.py``), far below the noise of a random split.
    """

    done = 0

    def step() -> None:
        nonlocal done
        done += 1
        if checkpoint is not None:
            checkpoint(done, FRC_STEPS)

    rng = np.random.default_rng(rng)
    if len(locs) < 2:
        raise ValueError(f"FRC needs at least 2 localizations, got {len(locs)}")
    xy = locs.positions_nm(("x", "y"))
    extent = robust_extent_nm(xy)
    if extent.n_outside:
        warnings.warn(outlier_warning(extent, xy, axes=("x", "y"), what="the FRC"), stacklevel=2)
        xy = xy[extent.inside]
    lo = extent.lo_nm
    side = float(np.max(extent.size_nm))
    pixel_nm = max(float(pixel_nm), side / max_pixels)
    n = int(np.ceil(side / pixel_nm)) + 1
    region = (lo[0], lo[0] + n * pixel_nm - 1e-9, lo[1], lo[1] + n * pixel_nm - 1e-9)
    half = rng.random(len(xy)) < 0.5
    step()
    a = render_histogram(xy[half], pixel_nm=pixel_nm, region_nm=region).image
    step()
    b = render_histogram(xy[~half], pixel_nm=pixel_nm, region_nm=region).image
    step()
    size = max(a.shape)
    dtype = np.dtype(dtype)
    window = np.outer(np.hanning(a.shape[0]), np.hanning(a.shape[1])).astype(dtype)
    # real images: the half spectrum (rfft2) holds every ring sum, the columns 0 < kx < size/2 standing for
    # themselves and their conjugates (weight 2); several times faster than the full complex spectrum
    from scipy import fft as sfft

    def spectrum(image: np.ndarray) -> np.ndarray:
        # rfft2 as its two passes (rows, in FRC_BLOCKS blocks, then columns), a checkpoint after each part
        rows = np.empty((image.shape[0], size // 2 + 1), dtype=np.result_type(dtype, np.complex64))
        for part in np.array_split(np.arange(image.shape[0]), FRC_BLOCKS):
            rows[part] = sfft.rfft(image[part].astype(dtype) * window[part], n=size, axis=1, workers=-1)
            step()
        out = sfft.fft(rows, n=size, axis=0, workers=-1, overwrite_x=True)
        step()
        return out

    fa = spectrum(a)
    fb = spectrum(b)
    ky = sfft.fftfreq(size, 1.0 / size)
    kx = sfft.rfftfreq(size, 1.0 / size)
    weight = np.full(len(kx), 2.0)
    weight[0] = 1.0
    if size % 2 == 0:
        weight[-1] = 1.0
    n_rings = size // 2
    def ring_sum(ring: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.bincount(ring, (values * weight).ravel(), minlength=n_rings)[:n_rings]

    num, power_a, power_b = np.zeros(n_rings), np.zeros(n_rings), np.zeros(n_rings)
    for part in np.array_split(np.arange(size), FRC_BLOCKS):  # ring sums over blocks of rows
        ring = np.rint(np.hypot(ky[part, None], kx[None, :])).astype(np.int64).ravel()
        ca, cb = fa[part], fb[part]
        num += ring_sum(ring, ca.real * cb.real + ca.imag * cb.imag)
        power_a += ring_sum(ring, ca.real**2 + ca.imag**2)
        power_b += ring_sum(ring, cb.real**2 + cb.imag**2)
        step()
    den = np.sqrt(power_a * power_b)
    frc = np.divide(num, den, out=np.zeros(n_rings), where=den > 0)
    freq = np.arange(n_rings) / (size * pixel_nm)
    # smooth lightly (3-ring moving average) before reading the crossing
    smooth = np.convolve(frc, np.ones(3) / 3, mode="same")
    below = np.flatnonzero((smooth < threshold) & (np.arange(n_rings) > 1))
    if len(below) == 0:
        resolution = float("nan")
    else:
        k = below[0]
        f0, f1, v0, v1 = freq[k - 1], freq[k], smooth[k - 1], smooth[k]
        f_cross = f0 + (v0 - threshold) * (f1 - f0) / (v0 - v1) if v0 != v1 else f1
        resolution = float(1.0 / f_cross)
    return FRCCurve(frequency_per_nm=freq, frc=frc, resolution_nm=resolution)
