"""The steps of one EM iteration of the SMSS smoother (:mod:`~smlm_drift.estimators.smss.bayes`):
reference density, link measurements, forward–backward over the window of states, new estimate."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from smlm_drift.estimators.common.filters import gaussian_filter_2d
from smlm_drift.estimators.common.grid import Grid, histogram_grid
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.smss.bins import Bins
from smlm_drift.estimators.smss.density import DENSITY_FLOOR, normalised
from smlm_drift.estimators.smss.emissions import (
    Events,
    emissions,
    fill_outside,
    grid_cells,
    link_directions,
)
from smlm_drift.estimators.smss.kernels import forward_backward
from smlm_drift.estimators.smss.link_steps import (
    LinkInformation,
    link_information,
    step_potentials,
)
from smlm_drift.estimators.smss.oriented_density import (
    LINE_COHERENCE,
    STRUCTURE_PASSES,
    OrientedKernels,
    line_coherence,
    oriented_density,
    oriented_kernels,
)
from smlm_drift.estimators.smss.posterior import posterior_centre, posterior_histogram

__all__ = ["SmootherProblem", "SmootherState", "reference_density", "link_measurements", "smooth_states",
           "update_states", "coarser_problem", "grid_coordinates", "state_on_grid", "kernels_on_finer_grid",
           "bin_radii"]

#: Posterior mass on the window edge above which the window is widened.
EDGE_MASS = 1e-3
#: Widenings allowed in all (over the EM iterations).
MAX_WIDENINGS = 3
#: After an iteration the window is re-centred and shrunk to this many posterior standard deviations (of the
#: widest bin) plus ``WINDOW_MARGIN_STEPS`` ...
WINDOW_STDS = 4.0
WINDOW_MARGIN_STEPS = 1
#: ... but never below this many grid steps.
MIN_WINDOW_STEPS = 3
#: Each bin's emissions only within its own radius of states (:func:`bin_radii`), and only the bins at the
#: window's edge evaluated when it widens; False evaluates every state of every bin (the exact reference).
PER_BIN_STATES = True
#: The oriented density's directions are recomputed when the drift moved by more than this fraction of the
#: smoothing since they were (RMS over bins).  0.6 was measured too: on the thesis preset it skips the third
#: structure tensor (0.6 s of 7-10 s) at 3.061 / 3.026 / 2.999 nm instead of 3.053 / 3.022 / 3.001 nm (seeds
#: 1-3), but on the storm-3d preset it keeps the directions of the coarse first iteration (a 6.2 nm move
#: less than 0.6 x its smoothing) and the lateral RMSE rises from 0.480 to 0.586 nm.
ORIENTATION_REFRESH = 0.25
#: The oriented kernels of the coarse first iterations are carried to the fine grid (:func:`state_on_grid`)
#: instead of computed again from the fine histogram.  Measured against False (smss-bayes defaults, seed 1-3):
#: thesis preset 3.072 / 3.041 / 3.015 nm against 3.064 / 3.033 / 3.011 nm, 0.2-0.3 s less of 2 s; its
#: 3000- and 5000-frame cuts 0.1-1.1 % higher RMSE (3.691 / 3.541 / 3.386 and 3.239 / 3.230 / 3.218 nm against
#: 3.667 / 3.516 / 3.382 and 3.205 / 3.212 / 3.198 nm).
CARRY_DIRECTIONS = True


@dataclass(frozen=True, eq=False)
class SmootherProblem:
    """What stays fixed over the EM iterations: the data on the grid and the resolved options."""

    xy_nm: np.ndarray  # (n, 2) positions
    frame: np.ndarray  # (n,) 0-based frames
    first_frame: int
    grid: Grid
    coords: np.ndarray  # (n, 2) (y, x) grid coordinates (grid_coordinates)
    bins: Bins  # by bin, and within a bin by blinking event
    events: Events
    links: np.ndarray  # consecutive-frame links (i, j)
    sigma_nm: float
    smooth_sigma_nm: float
    density: str  # "auto", "isotropic" or "oriented"
    use_links: bool

    @property
    def smooth_px(self) -> float:
        return self.smooth_sigma_nm / self.grid.pixel_nm

    @property
    def n_weight(self) -> float:
        """Each localization's share of the normalised isotropic density is ``1 / n_weight``."""
        return float(len(self.frame)) * (1 + DENSITY_FLOOR)


@dataclass(eq=False)
class SmootherState:
    """What the EM iterations update."""

    d0_nm: np.ndarray  # (n_bins, 2) centres of the windows of states (the current estimate)
    w: int  # window half-width, grid steps
    sigma_px: np.ndarray  # (2,) random-walk step std per bin
    step_source: str  # "given", "em" or "links"
    post: np.ndarray | None = None
    log_e: np.ndarray | None = None
    post_var_px: np.ndarray | None = None  # (n_bins,) posterior variance, added to the kernels
    consider_oriented: bool = False
    oriented: OrientedKernels | None = None
    oriented_at: np.ndarray | None = None
    n_weight_oriented: float = np.nan
    transfers: dict = field(default_factory=dict)  # the oriented kernels' transforms, the same every iteration
    widenings: int = 0
    edge_mass: float = 0.0
    links_isotropic: LinkInformation | None = None
    spread_px: np.ndarray | None = None  # (n_bins,) posterior spread around the estimate, larger axis (grid steps)


def bin_radii(spread_px: np.ndarray, w: int) -> np.ndarray:
    """Per bin the states its posterior can reach: ``WINDOW_STDS`` of its own spread `spread_px` (grid
    steps, around its estimate) plus ``WINDOW_MARGIN_STEPS``, at least ``MIN_WINDOW_STEPS``, at most `w`."""
    r = np.ceil(WINDOW_STDS * np.asarray(spread_px, dtype=float)) + WINDOW_MARGIN_STEPS
    return np.clip(r, min(MIN_WINDOW_STEPS, w), w).astype(np.int64)


def state_emissions(problem: SmootherProblem, state: SmootherState, theta: np.ndarray,
                    kernels: OrientedKernels | None, width: int, *, progress: Progress = None,
                    phase: str = "emissions", radius: np.ndarray | None = None,
                    previous: np.ndarray | None = None) -> np.ndarray:
    """Emissions at the current states' centres with this iteration's posterior spread, within each bin's
    `radius` (None: the whole window; negative: keep the bin's `previous` emissions); checkpoints between
    chunks of bins report `phase`."""
    def checkpoint(done: int, total: int) -> None:
        report(progress, done, total, phase)

    return emissions(theta, problem.coords, problem.bins, state.d0_nm / problem.grid.pixel_nm, width,
                     kernel_var_px=problem.smooth_px**2 + state.post_var_px, events=problem.events,
                     n_weight=problem.n_weight if kernels is None else state.n_weight_oriented, kernels=kernels,
                     post_var_px=state.post_var_px, radius=radius, out=previous,
                     checkpoint=checkpoint if progress is not None else None)


def _ring_mass(post: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Per bin the posterior mass on the ring of its radius (Chebyshev distance ``radius[k]`` from the centre)."""
    w = post.shape[1] // 2
    steps = np.abs(np.arange(-w, w + 1))
    distance = np.maximum(steps[:, None], steps[None, :])
    out = np.zeros(len(post))
    for r in np.unique(radius):
        sel = np.flatnonzero(radius == r)
        out[sel] = post[sel][:, distance == r].sum(axis=1)
    return out


def _histogram(problem: SmootherProblem, state: SmootherState, drift_bins_nm: np.ndarray) -> np.ndarray:
    """The reference histogram: localizations at the current estimate, spread over their posterior."""
    per_loc = segments_to_frames(problem.bins.centres, drift_bins_nm, problem.frame, kind="linear")
    if state.post is None:
        return histogram_grid(problem.xy_nm - per_loc, problem.grid)
    return posterior_histogram(problem.xy_nm, per_loc, problem.grid, state.post, problem.bins.index)


def _current_cells(problem: SmootherProblem, state: SmootherState, shape: tuple[int, int]):
    return grid_cells(problem.coords, state.d0_nm / problem.grid.pixel_nm, problem.bins.index, shape)


def reference_density(problem: SmootherProblem, state: SmootherState, drift_bins_nm: np.ndarray, *,
                      progress: Progress = None, phase: str = "reference density"
                      ) -> tuple[np.ndarray, OrientedKernels | None]:
    """The normalised reference density of this iteration and its oriented kernels (None: isotropic).

    ``density="auto"`` considers the oriented density once the data look line-like (median structure
    coherence at the localizations >= ``LINE_COHERENCE``; checked each iteration until they do) and then
    takes whichever density makes the localizations more likely, each scored without its own event.
    """
    hist = _histogram(problem, state, drift_bins_nm)
    report(progress, 1, 3, phase)
    if problem.density == "auto" and not state.consider_oriented:
        # cheap (a crop); repeated because the first, pre-estimate-corrected histogram can be too blurred
        coherence = line_coherence(hist, _current_cells(problem, state, hist.shape), smooth_px=problem.smooth_px)
        state.consider_oriented = coherence >= LINE_COHERENCE
        report(progress, 2, 3, phase)
    theta = None if problem.density == "oriented" else \
        normalised(gaussian_filter_2d(hist, problem.smooth_px))
    report(progress, 3, 3, phase)
    if not state.consider_oriented:
        return theta, None
    # the structure's directions change little once the drift is known to a fraction of the smoothing
    if state.oriented is None or \
            np.sqrt(np.mean((drift_bins_nm - state.oriented_at) ** 2)) > ORIENTATION_REFRESH * problem.smooth_sigma_nm:
        report(progress, 0, STRUCTURE_PASSES, f"{phase}: structure directions")
        state.oriented = oriented_kernels(hist, smooth_px=problem.smooth_px, checkpoint=lambda done, total: report(
            progress, done, total, f"{phase}: structure directions"))
        state.oriented_at = drift_bins_nm
    kernels = state.oriented

    def checkpoint(done: int, total: int) -> None:
        report(progress, done, total, f"{phase}: oriented smoothing")

    theta_oriented = oriented_density(hist, kernels, transfers=state.transfers,
                                      checkpoint=checkpoint if progress is not None else None)
    # a kernel per pixel does not conserve the total: each localization's share is of the actual one
    state.n_weight_oriented = float(theta_oriented.sum()) * (1 + DENSITY_FLOOR)
    theta_oriented = normalised(theta_oriented)
    # held-out likelihood of the localizations (each without its event) at the current estimate
    if theta is None or state_emissions(problem, state, theta_oriented, kernels, 0).sum() > \
            state_emissions(problem, state, theta, None, 0).sum():
        return theta_oriented, kernels
    return theta, None


def link_measurements(problem: SmootherProblem, state: SmootherState,
                      kernels: OrientedKernels | None) -> LinkInformation | None:
    """The links' step measurements (single-frame bins only), oriented along the structure where the
    density is; the isotropic ones are computed once."""
    if not problem.use_links:
        return None
    if kernels is None and state.links_isotropic is not None:
        return state.links_isotropic
    directions = None if kernels is None else \
        link_directions(kernels, _current_cells(problem, state, kernels.index.shape), problem.links)
    info = link_information(problem.xy_nm, problem.frame, problem.links, first_frame=problem.first_frame,
                            n_pairs=max(problem.bins.n - 1, 1), sigma_nm=problem.sigma_nm,
                            grid_nm=problem.grid.pixel_nm, directions=directions)
    if kernels is None:
        state.links_isotropic = info
    return info


def smooth_states(problem: SmootherProblem, state: SmootherState, theta: np.ndarray,
                  kernels: OrientedKernels | None, link_info: LinkInformation | None, *, progress: Progress = None,
                  phase: str = "") -> np.ndarray:
    """Forward–backward over the window of states; the window is widened (1.5×, at most ``MAX_WIDENINGS``
    times over the run) while posterior mass presses against its edge, and each bin's radius of evaluated
    states (:func:`bin_radii`) while its posterior presses against that — only the bins that press are
    evaluated again.  Sets ``state.post``, ``state.log_e`` and returns the expected squared steps per axis
    (px^2; NaN unless the step is learnt by EM, ``state.step_source == "em"``, the only reader)."""
    n_bins = problem.bins.n
    d0_px = state.d0_nm / problem.grid.pixel_nm
    radius = np.full(n_bins, state.w, np.int64) if state.spread_px is None or not PER_BIN_STATES else \
        bin_radii(state.spread_px, state.w)
    state.log_e = state_emissions(problem, state, theta, kernels, state.w, progress=progress, radius=radius,
                                  phase=f"{phase}: emissions ({np.mean((2 * radius + 1) ** 2):.0f} states per bin)")
    shift_px = np.diff(d0_px, axis=0)
    mu, tau = step_potentials(link_info, state.sigma_px, n_bins, shift_px)

    def checkpoint(done: int, total: int) -> None:
        report(progress, done, total, f"{phase}: forward-backward")

    radius_rounds = 0
    while True:
        report(progress, 0, 1, f"{phase}: forward-backward")
        state.post, sq, _ = forward_backward(state.log_e, shift_px[:, 0].copy(), shift_px[:, 1].copy(),
                                             mu[:, 0].copy(), mu[:, 1].copy(), tau[:, 0].copy(),
                                             tau[:, 1].copy(), checkpoint=checkpoint if progress is not None else None,
                                             step_moments=state.step_source == "em")
        # a bin whose posterior presses against its own radius gets a wider one
        pressed = (radius < state.w) & (_ring_mass(state.post, radius) > EDGE_MASS)
        if pressed.any() and radius_rounds <= MAX_WIDENINGS:
            radius_rounds += 1
            radius = np.where(pressed, np.minimum(np.ceil(radius * 1.5).astype(np.int64), state.w), radius)
            state.log_e = state_emissions(problem, state, theta, kernels, state.w, progress=progress,
                                          radius=np.where(pressed, radius, -1), previous=state.log_e,
                                          phase=f"{phase}: emissions ({int(pressed.sum())} bins widened)")
            continue
        edge = state.post[:, [0, -1], :].sum(axis=(1, 2)) + state.post[:, :, [0, -1]].sum(axis=(1, 2))
        state.edge_mass = float(edge.max())
        if state.edge_mass <= EDGE_MASS or state.widenings >= MAX_WIDENINGS:
            return sq
        # the window grows; the bins at its edge get the new states, the others keep theirs (their
        # posterior is within their radius) and are widened above if they come to press against it
        pressed = edge > EDGE_MASS if PER_BIN_STATES else np.ones(n_bins, bool)
        state.w = int(np.ceil(state.w * 1.5))
        state.widenings += 1
        state.log_e = _embedded(state.log_e, radius, state.w)
        radius = np.where(pressed, state.w, radius)
        state.log_e = state_emissions(problem, state, theta, kernels, state.w, progress=progress,
                                      radius=np.where(pressed, state.w, -1), previous=state.log_e,
                                      phase=f"{phase}: emissions ({(2 * state.w + 1) ** 2} states, "
                                            f"{int(pressed.sum())} bins)")


def _embedded(log_e: np.ndarray, radius: np.ndarray, w: int) -> np.ndarray:
    """Emissions (bins, n, n) within the larger window ``±w``: the same states, the new ones penalised as
    those beyond each bin's `radius` (:data:`~smlm_drift.estimators.smss.emissions.OUTSIDE_PENALTY`)."""
    n_bins, n, _ = log_e.shape
    pad = w - n // 2
    out = np.empty((n_bins, 2 * w + 1, 2 * w + 1))
    out[:, pad:pad + n, pad:pad + n] = log_e
    fill_outside(out, radius, w)
    return out


def update_states(problem: SmootherProblem, state: SmootherState, sq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Read the posterior: the new estimate (n_bins, 2; nm) and its std (n_bins, 2; nm).  Re-centres the
    states on the estimate, shrinks the window to the posterior's spread, learns the step by EM when that
    is its source, and keeps the posterior variance for the next reconstruction."""
    post, log_e, n_bins = state.post, state.log_e, problem.bins.n
    steps = np.arange(-state.w, state.w + 1)
    peak_y, peak_x = np.unravel_index(post.reshape(n_bins, -1).argmax(axis=1), post.shape[1:])
    rows = np.arange(n_bins)
    mean_y, std_y = posterior_centre(post.sum(axis=2), steps, log_e[rows, :, peak_x])
    mean_x, std_x = posterior_centre(post.sum(axis=1), steps, log_e[rows, peak_y, :])
    new = state.d0_nm + np.column_stack([mean_x, mean_y]) * problem.grid.pixel_nm
    if state.step_source == "em":
        state.sigma_px = np.sqrt(np.maximum(sq, 1e-4))
    # next iteration: states centred on the new estimate, window shrunk to the posterior's spread
    var_x = np.maximum(np.einsum("kij,j->k", post, steps**2) - mean_x**2, 0)
    var_y = np.maximum(np.einsum("kij,i->k", post, steps**2) - mean_y**2, 0)
    state.spread_px = np.sqrt(np.maximum(var_x, var_y))
    state.d0_nm = new.copy()
    # the common window: the widest bin's radius (bin_radii, at least MIN_WINDOW_STEPS)
    state.w = int(np.clip(np.ceil(WINDOW_STDS * state.spread_px.max()) + WINDOW_MARGIN_STEPS, MIN_WINDOW_STEPS,
                          state.w))
    # the next density holds each localization at its bin's posterior, spread by the smoothing kernel
    state.post_var_px = 0.5 * (var_x + var_y)
    return new, np.column_stack([std_x, std_y]) * problem.grid.pixel_nm


def coarser_problem(problem: SmootherProblem, factor: float) -> SmootherProblem:
    """The same problem on a grid `factor` times coarser over the same field."""
    old = problem.grid
    pixel_nm = old.pixel_nm * factor
    grid = Grid(x0=old.x0, y0=old.y0, pixel_nm=pixel_nm, ny=int(np.ceil(old.ny / factor)),
                nx=int(np.ceil(old.nx / factor)))
    return dataclasses.replace(problem, grid=grid, coords=grid_coordinates(problem.xy_nm, grid))


def grid_coordinates(xy_nm: np.ndarray, grid: Grid) -> np.ndarray:
    """Continuous grid coordinates (y, x) of the positions `xy_nm` (n, 2; x, y nm) on `grid`
    (:meth:`~smlm_drift.estimators.common.grid.Grid.coordinate`), pixels, shape (n, 2), column-major (read per
    axis): one array instead of ``np.column_stack`` of the two (four temporaries and a row-major copy)."""
    out = np.empty((len(xy_nm), 2), order="F")
    for column, axis in ((0, 1), (1, 0)):
        grid.coordinate(xy_nm[:, axis], axis=axis, out=out[:, column])
    return out


def kernels_on_finer_grid(kernels: OrientedKernels, factor: int, shape: tuple[int, int]) -> OrientedKernels:
    """The oriented kernels of a grid `factor` (an integer) times coarser, on the finer grid of `shape` over the
    same field (origin shared): each coarse pixel's kernel for its ``factor x factor`` fine pixels, its
    variances in fine pixels."""
    def finer(image: np.ndarray) -> np.ndarray:
        return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)[:shape[0], :shape[1]]

    if kernels.index.shape[0] * factor < shape[0] or kernels.index.shape[1] * factor < shape[1]:
        raise ValueError(f"a {kernels.index.shape} grid {factor}x coarser does not cover a {shape} one")
    return dataclasses.replace(kernels, index=finer(kernels.index), coherence=finer(kernels.coherence),
                               var_along_px=kernels.var_along_px * factor**2,
                               var_across_px=kernels.var_across_px * factor**2)


def state_on_grid(state: SmootherState, old: Grid, new: Grid) -> SmootherState:
    """The state in the pixels of another grid: the estimate (nm) and the posterior variance carry over,
    the window and the step are rescaled; the posterior itself (on the old grid) is dropped, so the next
    density is the histogram at the estimate; link measurements are rebuilt.  Oriented kernels are rebuilt on
    a coarser grid and carried to a finer one (an integer factor; :func:`kernels_on_finer_grid`), where they
    count as made at the current estimate: the structure tensor of the fine histogram (0.3 s of the thesis
    preset's 2 s) is not computed again.  Measured there (seeds 1-3): 3.072 / 3.041 / 3.015 nm with the carried
    directions, 3.064 / 3.033 / 3.011 nm with the fine grid's own."""
    factor = old.pixel_nm / new.pixel_nm
    post_var = state.post_var_px * factor**2
    w = max(int(np.ceil(state.w * factor)), 1)
    if post_var.any():  # the window the posterior's spread asks for, in the new pixels
        w = max(int(np.ceil(WINDOW_STDS * np.sqrt(post_var.max()))) + WINDOW_MARGIN_STEPS, MIN_WINDOW_STEPS)
    carried = None
    if CARRY_DIRECTIONS and state.oriented is not None and factor > 1 and float(factor).is_integer():
        carried = kernels_on_finer_grid(state.oriented, int(factor), (new.ny, new.nx))
    return SmootherState(d0_nm=state.d0_nm.copy(), w=w,
                         sigma_px=state.sigma_px * factor, step_source=state.step_source,
                         post_var_px=post_var, consider_oriented=state.consider_oriented,
                         widenings=state.widenings, oriented=carried,
                         oriented_at=None if carried is None else state.d0_nm.copy(),
                         spread_px=None if state.spread_px is None else state.spread_px * factor)
