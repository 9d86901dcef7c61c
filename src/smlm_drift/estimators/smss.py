"""Shift-matrix state space (SMSS; thesis ch. 3, ALGORITHMS.md §2): the thesis's greedy algorithm, 2D and 1D.

The sample density ``theta`` lives on a grid of ``grid_nm``; frames are binned
by ``bin_frames``.  For bin ``k`` and candidate shift ``d`` (grid steps within
``±max_step``) the Poisson log-likelihood of the bin's localizations under the
shifted density is, up to a constant, ``sum_i log theta(p_i - D(k-1) - d)``
(thesis eq. 3-15).  It is evaluated at the localizations' own grid cells:
O(localizations × candidates), no dense convolution of mostly empty frames.
The argmax (refined to sub-grid by a parabola) gives ``D(k)``; the density is
rebuilt from the corrected localizations and the loop repeats until the RMS
change of ``D`` is below ``tol_nm``.  The 1D variant runs the same on the x and
y marginal projections (thesis §3-5) and reports the likelihood mismatch
``e_x, e_y`` of eq. 5-1.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.defaults import estimation_axes, median_uncertainty_nm, validate_count, validate_positive
from smlm_drift.estimators.interpolate import segments_to_frames
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_smss2d", "estimate_drift_smss1d", "Grid", "histogram_grid", "density_grid", "log_density_from_histogram", "log_normalised", "normalised", "SmssDefaults", "smss_defaults"]

#: Floor added to the density (relative to its mean) so log theta stays finite off the structure.
DENSITY_FLOOR = 1e-3
#: Localizations per bin the greedy variants need for a defined argmax.
GREEDY_LOCS_PER_BIN = 150
#: Largest side of the density grid.
MAX_GRID_SIDE = 2048
#: The density grid pixel in localization-precision units (the thesis's zoom 15 on 100 nm px, sigma 10 nm).
GRID_SIGMAS = 0.67


@dataclass(frozen=True)
class Grid:
    """A density grid: origin (x0, y0) in nm, pixel, shape (ny, nx), padding in pixels."""

    x0: float
    y0: float
    pixel_nm: float
    ny: int
    nx: int


def make_grid(xy: np.ndarray, *, pixel_nm: float, pad_nm: float) -> Grid:
    lo = xy.min(axis=0) - pad_nm
    hi = xy.max(axis=0) + pad_nm
    nx = int(np.ceil((hi[0] - lo[0]) / pixel_nm)) + 1
    ny = int(np.ceil((hi[1] - lo[1]) / pixel_nm)) + 1
    return Grid(float(lo[0]), float(lo[1]), float(pixel_nm), ny, nx)


def histogram_grid(xy: np.ndarray, grid: Grid, *, weights: np.ndarray | None = None) -> np.ndarray:
    """Counts (or summed `weights`) of the positions `xy` (nm, (n, 2)) in the cells of `grid`, shape (ny, nx);
    positions outside fall in the border cells."""
    ix = np.clip(((xy[:, 0] - grid.x0) / grid.pixel_nm).astype(np.int64), 0, grid.nx - 1)
    iy = np.clip(((xy[:, 1] - grid.y0) / grid.pixel_nm).astype(np.int64), 0, grid.ny - 1)
    return np.bincount(iy * grid.nx + ix, weights=weights, minlength=grid.ny * grid.nx).reshape(grid.ny, grid.nx)


def density_grid(xy: np.ndarray, grid: Grid, *, smooth_nm: float, weights: np.ndarray | None = None) -> np.ndarray:
    """log of the Gaussian-smoothed histogram density on `grid`, with a floor (shape (ny, nx))."""
    return log_density_from_histogram(histogram_grid(xy, grid, weights=weights), grid, smooth_nm=smooth_nm)


def log_density_from_histogram(hist: np.ndarray, grid: Grid, *, smooth_nm: float) -> np.ndarray:
    """log of a (ny, nx) histogram smoothed by a Gaussian of `smooth_nm`, plus a floor, normalised to sum 1."""
    return log_normalised(ndimage.gaussian_filter(hist.astype(float), smooth_nm / grid.pixel_nm, mode="constant"))


def log_normalised(theta: np.ndarray) -> np.ndarray:
    """log of a smoothed histogram plus a floor (``DENSITY_FLOOR`` x its mean), normalised to sum 1."""
    return np.log(normalised(theta))


def normalised(theta: np.ndarray) -> np.ndarray:
    """A smoothed histogram plus a floor (``DENSITY_FLOOR`` x its mean), normalised to sum 1."""
    theta = theta + DENSITY_FLOOR * max(float(theta.mean()), 1e-12)
    return theta / theta.sum()


@dataclass(frozen=True)
class SmssDefaults:
    grid_nm: float
    smooth_nm: float
    bin_frames: int
    max_step_nm: float


def smss_defaults(locs: LocalizationTable, *, locs_per_bin: int, pre: DriftResult | None) -> SmssDefaults:
    """Data-derived defaults (thesis §6-2): grid from the precision, smoothing = precision, bins holding
    `locs_per_bin` localizations, maximum step from the pre-estimate's fastest change between bins."""
    sigma = median_uncertainty_nm(locs)
    extent = float(max(np.ptp(locs.x_nm), np.ptp(locs.y_nm), 1.0))
    grid = max(GRID_SIGMAS * sigma, extent / MAX_GRID_SIDE, 0.5)
    span = locs.last_frame - locs.first_frame + 1
    per_frame = len(locs) / span
    bin_frames = int(np.clip(np.ceil(locs_per_bin / per_frame), 1, max(span // 3, 1)))
    if pre is not None and pre.n_frames > bin_frames:
        steps = np.abs(np.diff(pre.drift_nm[::bin_frames, :2], axis=0))
        fastest = float(np.percentile(steps, 99)) if len(steps) else 0.0
    else:
        fastest = 0.0
    max_step = max(3.0 * fastest, 2.0 * grid, sigma)
    return SmssDefaults(grid_nm=grid, smooth_nm=sigma, bin_frames=bin_frames, max_step_nm=max_step)


def _bin_index(locs: LocalizationTable, bin_frames: int) -> tuple[np.ndarray, np.ndarray]:
    b = (locs.frame - locs.first_frame) // bin_frames
    n_bins = int(b.max()) + 1
    centres = np.bincount(b, weights=locs.frame.astype(float), minlength=n_bins) / np.maximum(
        np.bincount(b, minlength=n_bins), 1)
    empty = np.bincount(b, minlength=n_bins) == 0
    centres[empty] = locs.first_frame + (np.flatnonzero(empty) + 0.5) * bin_frames
    return b, centres


def _vertex(a: float, b: float, c: float) -> float:
    denom = a - 2 * b + c
    return 0.0 if denom >= 0 else float(np.clip(0.5 * (a - c) / denom, -0.5, 0.5))


def _shift_candidates(dims: int, d_max: int) -> np.ndarray:
    """Candidate shifts (grid steps) within ±d_max per axis, shape (n_candidates, dims), row-major order."""
    steps = np.arange(-d_max, d_max + 1)
    return np.stack(np.meshgrid(*([steps] * dims), indexing="ij"), axis=-1).reshape(-1, dims)


def _shift_surface(log_theta: np.ndarray, base: np.ndarray, d_max: int) -> np.ndarray:
    """``sum_i log theta(base_i - d)`` for every candidate shift d, as a (2 d_max + 1)^dims surface.

    `base` holds the localizations' continuous grid coordinates (axis order of `log_theta`); the density
    is looked up at their own cells, O(localizations x candidates).  Outside the grid: the floor.
    """
    dims = base.shape[1]
    cand = _shift_candidates(dims, d_max)
    shape = np.array(log_theta.shape)
    pos = np.floor(base).astype(np.int64)[:, None, :] - cand[None, :, :]  # (n_locs, n_candidates, dims)
    inside = np.all((pos >= 0) & (pos < shape), axis=2)
    values = np.where(inside, log_theta[tuple(np.moveaxis(np.clip(pos, 0, shape - 1), 2, 0))], log_theta.min())
    return values.sum(axis=0).reshape((2 * d_max + 1,) * dims)


def _greedy_pass(log_theta: np.ndarray, grid: Grid, coords: np.ndarray, order: np.ndarray, starts: np.ndarray,
                 n_bins: int, d_max: int, start_nm: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """One sweep of the thesis's greedy argmax over bins, for a density of any dimension (1 or 2 axes)."""
    dims = coords.shape[1]
    steps = np.arange(-d_max, d_max + 1)
    drift = np.zeros((n_bins, dims))
    surfaces = []
    previous = start_nm[0].copy()
    for k in range(n_bins):
        idx = order[starts[k] : starts[k + 1]]
        if len(idx) == 0:
            drift[k] = previous
            surfaces.append(np.full((len(steps),) * dims, np.nan))
            continue
        # continuous grid coordinates after removing D(k-1); 2D coords are (y, x), drift is (x, y)
        base = coords[idx] - (previous[::-1] if dims == 2 else previous) / grid.pixel_nm
        surface = _shift_surface(log_theta, base, d_max)
        best = np.unravel_index(int(np.argmax(surface)), surface.shape)
        offset = np.array(best, dtype=float) - d_max
        for axis in range(dims):
            if 0 < best[axis] < len(steps) - 1:
                lo = list(best)
                hi = list(best)
                lo[axis] -= 1
                hi[axis] += 1
                offset[axis] += _vertex(surface[tuple(lo)], surface[best], surface[tuple(hi)])
        # candidate order is (y, x) for 2D: convert the offset back to (x, y) nm
        shift_nm = (offset[::-1] if dims == 2 else offset) * grid.pixel_nm
        drift[k] = previous + shift_nm
        previous = drift[k]
        surfaces.append(surface)
    return drift, surfaces


def _prepare(locs: LocalizationTable, bin_frames: int):
    b, centres = _bin_index(locs, bin_frames)
    n_bins = len(centres)
    order = np.argsort(b, kind="stable")
    starts = np.searchsorted(b[order], np.arange(n_bins + 1))
    return b, centres, n_bins, order, starts


def _check(grid_nm, smooth_nm, bin_frames, max_step_nm, tol_nm, max_iter) -> None:
    validate_positive(grid_nm=grid_nm, smooth_nm=smooth_nm, bin_frames=bin_frames, max_step_nm=max_step_nm,
                      tol_nm=tol_nm)
    if max_step_nm < grid_nm:
        raise ValueError(f"max_step_nm={max_step_nm} is smaller than one grid step (grid_nm={grid_nm}); "
                         "increase max_step_nm or decrease grid_nm")
    validate_count(max_iter=max_iter)


def _pre_estimate(locs: LocalizationTable, *, max_pair_separation: int | None = None) -> DriftResult | None:
    """RCC drift (x, y) to start from; None for a single frame."""
    if locs.last_frame == locs.first_frame:
        return None
    from smlm_drift.estimators.cross_correlation import estimate_drift_rcc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return estimate_drift_rcc(locs, estimate_z=False, max_pair_separation=max_pair_separation)


def _run_smss(
    locs: LocalizationTable,
    *,
    one_d: bool,
    bin_frames: int | None,
    grid_nm: float | None,
    smooth_nm: float | None,
    max_step_nm: float | None,
    tol_nm: float,
    max_iter: int,
    initial: str,
    progress: Callable[[int, int], None] | None,
) -> DriftResult:
    start = time.perf_counter()
    estimation_axes(locs, False)
    if initial not in ("rcc", "none"):
        raise ValueError(f"initial must be 'rcc' or 'none', got {initial!r}")
    pre = _pre_estimate(locs)
    d = smss_defaults(locs, locs_per_bin=GREEDY_LOCS_PER_BIN, pre=pre)
    grid_nm = d.grid_nm if grid_nm is None else float(grid_nm)
    smooth_nm = d.smooth_nm if smooth_nm is None else float(smooth_nm)
    bin_frames = d.bin_frames if bin_frames is None else bin_frames
    max_step_nm = max(d.max_step_nm, grid_nm) if max_step_nm is None else float(max_step_nm)
    _check(grid_nm, smooth_nm, bin_frames, max_step_nm, tol_nm, max_iter)
    bin_frames = int(bin_frames)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    xy = locs.positions_nm(("x", "y"))
    b, centres, n_bins, order, starts = _prepare(locs, bin_frames)
    drift_bins = pre.at(centres) if (pre is not None and initial == "rcc") else np.zeros((n_bins, 2))
    pad = float(np.max(np.abs(drift_bins))) + 4 * max_step_nm + 3 * smooth_nm
    grid = make_grid(xy, pixel_nm=grid_nm, pad_nm=pad)
    d_max = max(int(np.ceil(max_step_nm / grid_nm)), 1)
    history = []
    surfaces: list = []
    for iteration in range(1, int(max_iter) + 1):
        per_loc = segments_to_frames(centres, drift_bins, locs.frame, kind="linear")
        corrected = xy - per_loc
        new = np.zeros_like(drift_bins)
        if one_d:
            for axis in range(2):
                hist_theta = _marginal_log_density(corrected[:, axis], grid, axis, smooth_nm)
                coord = ((xy[:, axis] - (grid.x0, grid.y0)[axis]) / grid_nm)[:, None]
                axis_drift, surfaces_axis = _greedy_pass(hist_theta, grid, coord, order, starts, n_bins, d_max,
                                                         drift_bins[:, axis:axis + 1])
                new[:, axis] = axis_drift[:, 0]
                surfaces = surfaces_axis if axis == 0 else surfaces
        else:
            log_theta = density_grid(corrected, grid, smooth_nm=smooth_nm)
            coords = np.column_stack([(xy[:, 1] - grid.y0) / grid_nm, (xy[:, 0] - grid.x0) / grid_nm])
            new, surfaces = _greedy_pass(log_theta, grid, coords, order, starts, n_bins, d_max, drift_bins)
        change = float(np.sqrt(np.mean((new - drift_bins) ** 2)))
        history.append(change)
        drift_bins = new
        if progress is not None:
            progress(iteration, int(max_iter))
        if change < tol_nm:
            break
    drift = segments_to_frames(centres, drift_bins, frames, kind="linear")
    drift -= drift[0]
    diagnostics = {"bin_centres": centres, "bin_drift_nm": drift_bins, "drift_change_nm": history,
                   "iterations": len(history), "likelihood_surfaces": surfaces, "grid": grid}
    if one_d:
        diagnostics["e_x"], diagnostics["e_y"] = likelihood_mismatch(
            xy, drift_bins, centres, locs.frame, order, starts, grid, smooth_nm, d_max)
    return DriftResult(
        frames=frames, drift_nm=drift, axes=("x", "y"), method="smss1d" if one_d else "smss2d",
        parameters={"bin_frames": bin_frames, "grid_nm": grid_nm, "smooth_nm": smooth_nm, "max_step_nm": max_step_nm,
                    "tol_nm": tol_nm, "max_iter": int(max_iter), "initial": initial},
        diagnostics=diagnostics, seconds=time.perf_counter() - start, frame_origin=locs.frame_origin,
    )


def _marginal_log_density(values: np.ndarray, grid: Grid, axis: int, smooth_nm: float) -> np.ndarray:
    origin, n = ((grid.x0, grid.nx), (grid.y0, grid.ny))[axis]
    i = np.clip(((values - origin) / grid.pixel_nm).astype(np.int64), 0, n - 1)
    hist = ndimage.gaussian_filter1d(np.bincount(i, minlength=n).astype(float), smooth_nm / grid.pixel_nm, mode="constant")
    hist += DENSITY_FLOOR * max(float(hist.mean()), 1e-12)
    return np.log(hist / hist.sum())


def _surfaces_at(log_theta: np.ndarray, coords: np.ndarray, order: np.ndarray, starts: np.ndarray, n_bins: int,
                 d_max: int, centre_px: np.ndarray) -> list[np.ndarray]:
    """Log-likelihood surface of each bin over shifts (grid steps) around its own drift `centre_px`."""
    return [_shift_surface(log_theta, coords[order[starts[k] : starts[k + 1]]] - centre_px[k], d_max)
            for k in range(n_bins)]


def _softmax(values: np.ndarray) -> np.ndarray:
    e = np.exp(values - values.max())
    return e / e.sum()


def likelihood_mismatch(xy: np.ndarray, drift_bins: np.ndarray, centres: np.ndarray, frames: np.ndarray,
                        order: np.ndarray, starts: np.ndarray, grid: Grid, smooth_nm: float,
                        d_max: int) -> tuple[float, float]:
    """The likelihood mismatch ``e_x, e_y`` of thesis eq. 5-1, at convergence.

    For each bin, the 2D shift likelihood marginalised over the other axis is
    compared with the 1D likelihood of the projection.  Both are taken per
    localization (the bin's log-likelihood divided by its number of
    localizations: the likelihood of one localization, geometric mean over the
    bin; the bin's full likelihood is so peaked that any two models either
    agree or disagree completely) and normalised to distributions over the
    candidate shifts (eq. 5-1 subtracts raw likelihoods, whose scale differs
    between the models); the mismatch is their total-variation distance (0 =
    the 1D model loses nothing, up to 2), averaged over bins.
    """
    per_loc = segments_to_frames(centres, drift_bins, frames, kind="linear")
    corrected = xy - per_loc
    log_theta = density_grid(corrected, grid, smooth_nm=smooth_nm)
    coords2 = np.column_stack([(xy[:, 1] - grid.y0) / grid.pixel_nm, (xy[:, 0] - grid.x0) / grid.pixel_nm])
    centre2 = drift_bins[:, ::-1] / grid.pixel_nm
    s2 = _surfaces_at(log_theta, coords2, order, starts, len(centres), d_max, centre2)
    mismatch = []
    for axis in range(2):  # 0: x, 1: y
        log_1d = _marginal_log_density(corrected[:, axis], grid, axis, smooth_nm)
        origin = (grid.x0, grid.y0)[axis]
        coords1 = ((xy[:, axis] - origin) / grid.pixel_nm)[:, None]
        s1 = _surfaces_at(log_1d, coords1, order, starts, len(centres), d_max, drift_bins[:, axis:axis + 1] / grid.pixel_nm)
        tv = []
        for k in range(len(centres)):
            if starts[k + 1] == starts[k]:
                continue
            n_k = starts[k + 1] - starts[k]
            p2 = _softmax(s2[k] / n_k).sum(axis=0 if axis == 0 else 1)  # surfaces are (y, x): sum out the other axis
            tv.append(float(np.abs(p2 - _softmax(s1[k] / n_k)).sum()))
        mismatch.append(float(np.mean(tv)) if tv else float("nan"))
    return mismatch[0], mismatch[1]


_DOC = """
    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).
    bin_frames : int, optional
        Frames per bin (default: bins of about 150 localizations).
    grid_nm : float, optional
        Density grid pixel (default 0.67 × the localization precision, the
        thesis's zoom 15 at 100 nm/px and sigma 10 nm).
    smooth_nm : float, optional
        Gaussian smoothing of the reference density (default the precision).
    max_step_nm : float, optional
        Largest shift searched per bin (default 3 × the fastest change between
        bins of an RCC pre-estimate, at least 2 grid steps).
    tol_nm : float
        Stop when the RMS change of the drift between iterations is below this.
    max_iter : int
        Most reconstruction iterations.
    initial : {"rcc", "none"}
        Starting drift for the first reference density (the thesis starts from none).
    progress : callable(done, total), optional
        Called after each iteration; raise from it to cancel.
"""


def estimate_drift_smss2d(
    locs: LocalizationTable,
    *,
    bin_frames: int | None = None,
    grid_nm: float | None = None,
    smooth_nm: float | None = None,
    max_step_nm: float | None = None,
    tol_nm: float = 1.0,
    max_iter: int = 10,
    initial: str = "rcc",
    progress: Callable[[int, int], None] | None = None,
) -> DriftResult:
    return _run_smss(locs, one_d=False, bin_frames=bin_frames, grid_nm=grid_nm, smooth_nm=smooth_nm,
                     max_step_nm=max_step_nm, tol_nm=tol_nm, max_iter=max_iter, initial=initial, progress=progress)


def estimate_drift_smss1d(
    locs: LocalizationTable,
    *,
    bin_frames: int | None = None,
    grid_nm: float | None = None,
    smooth_nm: float | None = None,
    max_step_nm: float | None = None,
    tol_nm: float = 1.0,
    max_iter: int = 10,
    initial: str = "rcc",
    progress: Callable[[int, int], None] | None = None,
) -> DriftResult:
    return _run_smss(locs, one_d=True, bin_frames=bin_frames, grid_nm=grid_nm, smooth_nm=smooth_nm,
                     max_step_nm=max_step_nm, tol_nm=tol_nm, max_iter=max_iter, initial=initial, progress=progress)


estimate_drift_smss2d.__doc__ = ("Greedy 2D SMSS (thesis Fig. 3-15): per-bin argmax of the shift likelihood, "
                                 "reconstruction, iteration.\n" + _DOC + "\n    Returns\n    -------\n    DriftResult\n"
                                 "        Diagnostics: per-iteration drift change, likelihood surface of each bin, grid.\n")
estimate_drift_smss1d.__doc__ = ("1D SMSS on the x and y marginal projections (thesis §3-5), with the likelihood "
                                 "mismatch e_x, e_y (eq. 5-1) in the diagnostics.\n" + _DOC +
                                 "\n    Returns\n    -------\n    DriftResult\n")
