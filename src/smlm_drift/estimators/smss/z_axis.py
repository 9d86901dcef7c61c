"""z after the lateral drift (every estimator but the cross-correlations): the z smoother (:mod:`.z_states`) on
bins of its own, from a z pre-estimate or its own coarse pass; and the lateral view of a 3D pre-estimate."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.defaults import median_uncertainty_nm
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.common.z_precision import ZPrecision, z_precision_nm
from smlm_drift.estimators.smss.bins import bin_localizations
from smlm_drift.estimators.smss.z_states import Z_WINDOW_STATES, ZStates, estimate_z_bins
from smlm_drift.table import LocalizationTable

__all__ = ["lateral_view", "z_drift_after_lateral", "z_bin_frames", "ZTrace", "MIN_PEAKED_FRACTION", "Z_LOCS_PER_BIN",
           "AFTER_COARSE_Z_WINDOW_STATES"]

#: The coarse pass uses whole blinking events of at most about this many localizations (it only has to
#: bring z within the fine window of +-1.2 precisions; 30k instead of 60k: the same z to 0.0003 nm on
#: storm-3d and dna-paint-3d, seed 1).
COARSE_Z_MAX_LOCS = 30_000
#: Localizations per z bin.  The lateral bins can be single frames (fast lateral drift); a z bin needs enough
#: localizations for its own likelihood peak: with smss-bayes' 2-frame bins (30 localizations) a small 3D set
#: gave z 11.5 nm, with 500-localization bins 3.1 nm; storm-3d 0.53 / 0.55 / 0.55 nm and dna-paint-3d
#: 0.24 / 0.23 / 0.23 nm at 200 / 500 / 1000 (seed 1).
Z_LOCS_PER_BIN = 500
#: Without a z pre-estimate, z starts from the z smoother on this many long bins ...
COARSE_Z_BINS = 32
#: ... on states this many z precisions apart (10 states either side: +-10 precisions before any widening;
#: 0.5 widened once on dna-paint-3d, the same z to 0.001 nm).
COARSE_Z_STATE_SIGMAS = 1.0
#: First window of the z smoother after the coarse pass (states either side; ``Z_WINDOW_STATES`` from a
#: given pre-estimate).  The coarse start is within 2.7 states of the first posterior centre, whose std is
#: at most 1.3 states (dna-paint-3d / storm-3d, seed 1): 8 states keep the edge 4 stds away.
AFTER_COARSE_Z_WINDOW_STATES = 8
#: Fewer bins than this fraction with a z likelihood peak of their own: the z trace is mostly the prior's
#: interpolation, and the user is told so.
MIN_PEAKED_FRACTION = 0.5


def lateral_view(result: DriftResult | None) -> DriftResult | None:
    """`result` with its x and y only (a 3D first pass seen by the lateral smoother exactly as a 2D one)."""
    if result is None or "z" not in result.axes:
        return result
    keep = [result.axes.index(a) for a in ("x", "y")]
    return result.replace(drift_nm=result.drift_nm[:, keep], axes=("x", "y"),
                          std_nm=None if result.std_nm is None else result.std_nm[:, keep])


@dataclass(frozen=True, eq=False)
class ZTrace:
    """z drift of every frame from ``frames[0]`` to ``frames[-1]`` (nm), its posterior std (nm), the
    smoother's per-bin result and the parameters it used."""

    drift_nm: np.ndarray
    std_nm: np.ndarray
    states: ZStates
    parameters: dict


def z_bin_frames(n_locs: int, n_frames: int) -> int:
    """Frames per z bin: bins of about ``Z_LOCS_PER_BIN`` localizations (the z states' own bins, whatever
    the lateral estimator's)."""
    return max(int(np.ceil(Z_LOCS_PER_BIN * n_frames / max(n_locs, 1))), 1)


def _coarse_start(locs: LocalizationTable, *, xy_nm: np.ndarray, frames: np.ndarray, events, sigma_xy_nm: float,
                  precision: ZPrecision, centres: np.ndarray, checkpoint=None) -> np.ndarray:
    """A first z estimate at `centres` (frames) from zero: the z smoother on ``COARSE_Z_BINS`` long bins of
    every n-th blinking event (at most about ``COARSE_Z_MAX_LOCS`` localizations),
    on states ``COARSE_Z_STATE_SIGMAS`` x the z precision apart (+-10 states, widened while needed), to a
    tolerance of a tenth of the precision."""
    bin_frames = max(int(np.ceil(len(frames) / COARSE_Z_BINS)), 1)
    every = int(np.ceil(len(locs) / COARSE_Z_MAX_LOCS))
    keep = np.flatnonzero(events[0] % every == 0)  # whole blinking events, so each is still left out whole
    _, event = np.unique(events[0][keep], return_inverse=True)
    members = np.argsort(event, kind="stable").astype(np.int64)
    start = np.concatenate([[0], np.cumsum(np.bincount(event))]).astype(np.int64)
    sub = locs.take(keep)
    coarse = bin_localizations(sub, bin_frames, within=event)
    per_loc = None if precision.per_loc_nm is None else precision.per_loc_nm[keep]
    states = estimate_z_bins(z_nm=sub.z_nm, xy_nm=xy_nm[keep], bins=coarse, events=(event.astype(np.int64), start, members),
                             z0_bins_nm=np.zeros(coarse.n), lateral_sigma_nm=sigma_xy_nm, sigma_z_nm=precision.sigma_nm,
                             sigma_z_per_loc_nm=per_loc, tol_nm=0.1 * precision.sigma_nm,
                             state_pixel_sigmas=COARSE_Z_STATE_SIGMAS, checkpoint=checkpoint)
    return np.interp(centres, coarse.centres, states.drift_nm)


def z_drift_after_lateral(
    locs: LocalizationTable,
    *,
    lateral_nm: np.ndarray,
    frames: np.ndarray,
    events: tuple[np.ndarray, np.ndarray, np.ndarray],
    links: np.ndarray,
    pre: DriftResult | None,
    tol_nm: float,
    progress: Progress = None,
    phase: str = "z drift",
) -> ZTrace:
    """z drift per frame with the lateral drift `lateral_nm` (n_frames, 2; for `frames`) removed.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations with z (nm).
    lateral_nm : ndarray of shape (n_frames, 2)
        Lateral drift of every frame in `frames` (nm).
    frames : ndarray of int, shape (n_frames,)
        Consecutive frames from the table's first to its last.
    events : (event, start, members)
        Blinking events, left out of each localization's z profile.
    links : ndarray of int, shape (n_links, 2)
        Consecutive-frame links (the z precision when the table has no z-uncertainty column).
    pre : DriftResult or None
        Starting estimate with a ``z`` axis (e.g. RCC's z profiles); without one (None, or x and y only)
        z starts from the z smoother on long bins.
    tol_nm : float
        Convergence tolerance of the z smoother (nm).
    progress : callable(done, total, phase), optional
        Called at the z smoother's checkpoints with ``"{phase}: ..."`` (raise from it to cancel).
    phase : str
        The calling method's name for this stage.
    """
    def checkpoint(step: str) -> None:
        report(progress, 0, 1, f"{phase}: {step}")

    sigma_xy = median_uncertainty_nm(locs)
    bins = bin_localizations(locs, z_bin_frames(len(locs), len(frames)), within=events[0])
    precision = z_precision_nm(locs, links=links, lateral_sigma_nm=sigma_xy)
    xy = locs.positions_nm(("x", "y")) - lateral_nm[locs.frame - frames[0]]
    if pre is not None and "z" in pre.axes:
        z0 = pre.at(bins.centres, axes=("z",))[:, 0]
        window = Z_WINDOW_STATES
    else:
        z0 = _coarse_start(locs, xy_nm=xy, frames=frames, events=events, sigma_xy_nm=sigma_xy,
                           precision=precision, centres=bins.centres,
                           checkpoint=lambda step: checkpoint(f"coarse pass: {step}"))
        window = AFTER_COARSE_Z_WINDOW_STATES
    states = estimate_z_bins(z_nm=locs.z_nm, xy_nm=xy, bins=bins, events=events, z0_bins_nm=z0,
                             lateral_sigma_nm=sigma_xy, sigma_z_nm=precision.sigma_nm,
                             sigma_z_per_loc_nm=precision.per_loc_nm, tol_nm=tol_nm, window_states=window,
                             checkpoint=checkpoint)
    if states.peaked_fraction < MIN_PEAKED_FRACTION:
        warnings.warn(f"z drift: only {states.peaked_fraction:.0%} of the {bins.n} bins hold z information of their "
                      "own (localizations with other blinking events of their structure in the same lateral cell); the "
                      "z drift of the others is interpolated by the prior - use longer bins (bin_frames) or data with "
                      "more localizations per structure", stacklevel=4)
    centres = bins.centres
    drift = segments_to_frames(centres, states.drift_nm[:, None], frames, kind="linear")[:, 0]
    std = segments_to_frames(centres, states.std_nm[:, None], frames, kind="linear")[:, 0]
    std = np.clip(std, states.std_nm.min(), None)
    parameters = {"z_bin_frames": z_bin_frames(len(locs), len(frames)), "z_precision_nm": precision.sigma_nm, "z_precision_source": precision.source,
                  "z_step_std_nm": states.step_std_nm, "z_iterations": states.iterations, "z_prior": states.prior,
                  "z_window_half_width_nm": states.window_nm, "z_peaked_bin_fraction": states.peaked_fraction}
    return ZTrace(drift_nm=drift, std_nm=std, states=states, parameters=parameters)
