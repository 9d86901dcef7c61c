"""A reference density for SMSS that follows line-like structures: smooth along them, sharp across them.

On filaments (microtubules, actin) a localization tells the drift only across its filament, and the
isotropic smoothed histogram blurs exactly that direction: its profile across a filament is
``sqrt(sigma^2 + smooth^2)`` wide where the localizations' own is ``sigma``.  Smoothing less makes the
density noisy, because few localizations fall near any point.  Here the smoothing is anisotropic and
follows the structure: ``ALONG_FACTOR x smooth`` along the local direction (many localizations pooled,
little noise) and ``ACROSS_FRACTION x smooth`` across it (a sharper profile).  The local direction and
how line-like the neighbourhood is come from the structure tensor of the smoothed histogram
(direction of least intensity change; coherence ``(l1 - l2) / (l1 + l2)`` of its eigenvalues).  Pixels
whose neighbourhood is not line-like keep the isotropic kernel.

Each pixel uses one of ``ORIENTATIONS`` directions (nearest; at most 5.6 degrees off), so the density
is ``ORIENTATIONS + 1`` FFT convolutions of the histogram, each read where its direction applies.  The
kernels are sampled Gaussians (:func:`sampled_kernel`), the very values the left-out contributions in
:func:`smlm_drift.estimators.smss.emission_kernels.oriented_emission_surfaces` subtract in closed form: where a
localization's own event is most of the density, a kernel that differed by 1e-3 (a transfer function
cut at the Nyquist frequency) left a remainder as large as the density floor and cost a nat.

Measured on the ``thesis`` preset (benchmarks/density_ceiling.py): with the data corrected by the true
drift, one smoother pass gives 3.40 nm with the isotropic density and 3.18 nm with this one.


References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy import fft, ndimage

from smlm_drift.estimators.common.threads import worker_threads
from smlm_drift.estimators.smss.emission_kernels import KERNEL_CUTOFF_D2

__all__ = ["OrientedKernels", "line_coherence", "oriented_kernels", "oriented_density", "sampled_kernel",
           "structure_tensor_field"]

#: Number of kernel directions over 180 degrees.
ORIENTATIONS = 16
#: Kernel std across a structure, in units of the isotropic smoothing.
ACROSS_FRACTION = 0.7
#: Kernel std along a structure, in units of the isotropic smoothing (filaments are straight on this scale).
ALONG_FACTOR = 3.0
#: Pixels with a structure-tensor coherence below this keep the isotropic kernel.
COHERENCE_MIN = 0.3
#: The oriented density is considered (and then chosen by held-out likelihood) when the median coherence
#: at the localizations reaches this.  Measured with the true drift removed: thesis preset (filaments)
#: 0.77, DNA-PAINT-like clusters 0.36; at the first smss-bayes iteration (RCC-corrected) the thesis preset
#: gives 0.56, a 20,000-localization filament set 0.36 and 0.57 one iteration later.
LINE_COHERENCE = 0.45
#: Side (px) of the window in which :func:`line_coherence` looks.
GATE_SIDE_PX = 512


@dataclass(frozen=True)
class OrientedKernels:
    """The kernel of every pixel: ``index`` (ny, nx), into ``ORIENTATIONS`` directions and, last, the
    isotropic kernel.  Per kernel (shape (ORIENTATIONS + 1,)): its direction's ``cos`` and ``sin`` (x, y)
    and its variances along and across it (px^2); ``coherence`` (ny, nx), how line-like each pixel's
    neighbourhood is (0 to 1)."""

    index: np.ndarray
    coherence: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    var_along_px: np.ndarray
    var_across_px: np.ndarray


#: 1D Gaussian passes of :func:`structure_tensor_field` (five 2D filters), each followed by a checkpoint.
STRUCTURE_PASSES = 10


def structure_tensor_field(hist: np.ndarray, *, scale_px: float,
                           checkpoint: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Direction of the structure (radians in [0, pi), x towards y, per pixel) and coherence in [0, 1]:
    gradients of the histogram smoothed by `scale_px`, tensor averaged over twice that.

    The images of one stage (the two gradients, the three tensor components) are filtered in parallel
    threads (``scipy.ndimage`` releases the GIL; the same numbers as one after the other)."""
    hist = np.asarray(hist, dtype=np.float32)  # directions need no more; halves the filtering cost
    done = [0]
    threads = min(worker_threads(), 3)

    def smoothed(images: list[np.ndarray], sigma: float, orders: list[tuple[int, int]]) -> list[np.ndarray]:
        # gaussian_filter's own sequence of 1D passes (axis 0, then 1) per image, a checkpoint after each
        def one_pass(args: tuple[np.ndarray, tuple[int, int]], axis: int) -> np.ndarray:
            image, order = args
            return ndimage.gaussian_filter1d(image, sigma, axis=axis, order=order[axis], mode="constant",
                                             truncate=4.0)

        for axis in (0, 1):
            if threads > 1:
                with ThreadPoolExecutor(threads) as pool:
                    images = list(pool.map(lambda args: one_pass(args, axis), zip(images, orders)))
            else:
                images = [one_pass(args, axis) for args in zip(images, orders)]
            for _ in images:
                done[0] += 1
                if checkpoint is not None:
                    checkpoint(done[0], STRUCTURE_PASSES)
        return images

    gx, gy = smoothed([hist, hist], scale_px, [(0, 1), (1, 0)])
    jxx, jyy, jxy = smoothed([gx * gx, gy * gy, gx * gy], 2 * scale_px, [(0, 0)] * 3)
    gradient_angle = 0.5 * np.arctan2(2 * jxy, jxx - jyy)
    coherence = np.sqrt((jxx - jyy) ** 2 + 4 * jxy**2) / np.maximum(jxx + jyy, np.float32(1e-30))
    return np.mod(gradient_angle + 0.5 * np.pi, np.pi), coherence


def line_coherence(hist: np.ndarray, cells: tuple[np.ndarray, np.ndarray], *, smooth_px: float) -> float:
    """Median structure coherence at the localizations' cells ``(iy, ix)`` of `hist` (near 1 on filaments),
    measured in a window of at most ``GATE_SIDE_PX`` pixels around their median cell (cost independent of
    the field size)."""
    iy, ix = cells
    half = GATE_SIDE_PX // 2
    y0 = int(np.clip(np.median(iy) - half, 0, max(hist.shape[0] - GATE_SIDE_PX, 0)))
    x0 = int(np.clip(np.median(ix) - half, 0, max(hist.shape[1] - GATE_SIDE_PX, 0)))
    crop = hist[y0:y0 + GATE_SIDE_PX, x0:x0 + GATE_SIDE_PX]
    inside = (iy >= y0) & (iy < y0 + crop.shape[0]) & (ix >= x0) & (ix < x0 + crop.shape[1])
    if not inside.any():
        return 0.0
    _, coherence = structure_tensor_field(crop, scale_px=smooth_px)
    return float(np.median(coherence[iy[inside] - y0, ix[inside] - x0]))


def oriented_kernels(hist: np.ndarray, *, smooth_px: float,
                     checkpoint: Callable[[int, int], None] | None = None) -> OrientedKernels:
    """Kernel of every pixel of `hist` (the histogram the density is built from) for isotropic smoothing
    `smooth_px`: oriented where the neighbourhood is line-like, isotropic elsewhere."""
    direction, coherence = structure_tensor_field(hist, scale_px=smooth_px, checkpoint=checkpoint)
    index = np.rint(direction / (np.pi / ORIENTATIONS)).astype(np.int16) % ORIENTATIONS
    index[coherence < COHERENCE_MIN] = ORIENTATIONS
    angles = np.pi * np.arange(ORIENTATIONS) / ORIENTATIONS
    along = np.full(ORIENTATIONS + 1, (ALONG_FACTOR * smooth_px) ** 2)
    across = np.full(ORIENTATIONS + 1, (ACROSS_FRACTION * smooth_px) ** 2)
    along[-1] = across[-1] = smooth_px**2
    return OrientedKernels(index=index, coherence=coherence, cos=np.append(np.cos(angles), 1.0), sin=np.append(np.sin(angles), 0.0),
                           var_along_px=along, var_across_px=across)


def _transfer(kernels: OrientedKernels, k: int, reach: int, shape: tuple[int, int], cache: dict) -> np.ndarray:
    """rfft2 of kernel `k` centred on the origin of a circular grid of `shape`; real (the kernel is
    point-symmetric).  Direction ``pi - phi`` is direction ``phi`` mirrored: its transform is the same with
    ``fy -> -fy``, so only half the directions are transformed."""
    key = (k, reach, shape)
    if key not in cache:
        mirror = (ORIENTATIONS - k) % ORIENTATIONS if k < ORIENTATIONS else k
        if mirror < k:
            rows = (-np.arange(shape[0])) % shape[0]
            cache[key] = _transfer(kernels, mirror, reach, shape, cache)[rows]
        else:
            # the kernel centred on the origin of the circular grid (offset m at index m mod the side)
            offsets = np.arange(-reach, reach + 1)
            centred = np.zeros(shape, dtype=np.float32)
            centred[np.ix_(offsets % shape[0], offsets % shape[1])] = sampled_kernel(kernels, k, reach)
            cache[key] = fft.rfft2(centred, workers=worker_threads()).real.copy()
    return cache[key]


def sampled_kernel(kernels: OrientedKernels, k: int, reach: int) -> np.ndarray:
    """Kernel `k` sampled at integer offsets within ``±reach`` px, shape (2 reach + 1,) * 2 (dy, dx): the
    Gaussian density (continuous normalisation), cut where its Mahalanobis distance squared reaches
    ``KERNEL_CUTOFF_D2`` — exactly the values the emissions subtract."""
    m = np.arange(-reach, reach + 1, dtype=float)
    dy, dx = np.meshgrid(m, m, indexing="ij")
    c, s = kernels.cos[k], kernels.sin[k]
    va, vc = kernels.var_along_px[k], kernels.var_across_px[k]
    d2 = (dx * c + dy * s) ** 2 / va + (-dx * s + dy * c) ** 2 / vc
    return np.where(d2 < KERNEL_CUTOFF_D2, np.exp(-0.5 * d2) / (2 * np.pi * np.sqrt(va * vc)), 0.0)


def _pixel_groups(kernels: OrientedKernels, shape: tuple[int, int], cache: dict
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels grouped by kernel (raveled indices, stable order), the groups' bounds and the pixels'
    positions in the raveled transform grid of `shape`; kept in `cache` for the same `kernels` (the EM
    iterations that keep the structure directions)."""
    held = cache.get("pixel_groups")
    if held is None or held[0] is not kernels or held[1] != shape:
        nx = kernels.index.shape[1]
        order = np.argsort(kernels.index, axis=None, kind="stable")
        bounds = np.searchsorted(kernels.index.ravel()[order], np.arange(len(kernels.cos) + 1))
        held = (kernels, shape, order, bounds, (order // nx) * shape[1] + order % nx)
        cache["pixel_groups"] = held
    return held[2], held[3], held[4]


def oriented_density(hist: np.ndarray, kernels: OrientedKernels, *, transfers: dict | None = None,
                     checkpoint: Callable[[int, int], None] | None = None) -> np.ndarray:
    """`hist` (ny, nx) smoothed by every pixel's own kernel (:func:`sampled_kernel`; zero outside the grid);
    same shape.  `transfers`: a dict kept between calls with the same kernel variances and grid shape (the
    EM iterations), to reuse the kernels' transforms (real, float32, about 2 bytes per pixel and kernel) and,
    while `kernels` is the same object, the pixels' grouping by kernel (16 bytes per pixel).
    `checkpoint(done, total)` is called after each direction's convolution (raise from it to cancel)."""
    ny, nx = hist.shape
    reach = int(np.ceil(np.sqrt(KERNEL_CUTOFF_D2 * kernels.var_along_px.max())))
    shape = (fft.next_fast_len(ny + reach, real=True), fft.next_fast_len(nx + reach, real=True))
    # single precision: the density needs ~1e-6 relative accuracy (its floor is 1e-3 of the mean), and it halves
    # the cost of the transforms
    spectrum = fft.rfft2(hist.astype(np.float32), s=shape, workers=worker_threads())
    transfers = {} if transfers is None else transfers
    order, bounds, padded_at = _pixel_groups(kernels, shape, transfers)
    out = np.zeros(ny * nx)
    product = np.empty_like(spectrum)
    for k in range(len(kernels.cos)):
        if bounds[k] == bounds[k + 1]:
            continue
        transfer = _transfer(kernels, k, reach, shape, transfers)
        # circular convolution: the padding of `reach` keeps the wrap-around outside the grid
        np.multiply(spectrum, transfer, out=product)
        smoothed = fft.irfft2(product, s=shape, workers=worker_threads(), overwrite_x=True).ravel()
        here = order[bounds[k]:bounds[k + 1]]
        out[here] = smoothed[padded_at[bounds[k]:bounds[k + 1]]]
        if checkpoint is not None:
            checkpoint(k + 1, len(kernels.cos))
    # single-precision round-off leaves values of ~1e-7 of the maximum, of either sign, where there is nothing
    return np.maximum(out, 0.0).reshape(ny, nx)
