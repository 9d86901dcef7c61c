"""Track-based PLSS: the absolute drift as state, constrained by tracks that span many frames
(docs/algorithms.md, "Tracks and sites"; beyond the thesis).

Model per axis, for localization ``i`` of group ``g`` in frame ``k``::

    x_i = p_g + D(k) + noise_i,     noise_i ~ N(0, sigma_i^2)
    D(k+1) = D(k) + w(k),           w ~ N(0, q)

Groups are tracks (links across gaps of up to ``max_gap_frames``) and, when ``site_radius_nm > 0``, tracks
whose mean positions coincide (the same binding site revisited).  The group positions ``p_g`` are nuisance
parameters.  The MAP estimate of ``D`` solves a sparse linear system (:mod:`.track_solver`).  Groups are
rebuilt on the corrected positions and the estimate repeated until the grouping no longer changes.
Because every group ties together all the frames it spans, the error stays bounded instead of growing
like the square root of time.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.estimators.auto import AUTO_TRACKS_ON_TIME_FRAMES
from smlm_drift.estimators.common.contract import options_contract
from smlm_drift.estimators.common.defaults import (
    estimation_axes,
    median_uncertainty_nm,
    validate_count,
    validate_positive,
)
from smlm_drift.estimators.common.jumps import (
    bump_frame_indices,
    bump_vectors_nm,
    jump_steps_nm,
    stage_bumps_parameters,
    stage_jumps,
)
from smlm_drift.estimators.common.labels import count_distinct
from smlm_drift.estimators.common.linking import (
    FrameOrder,
    default_link_radius_nm,
    link_step_variance_nm2,
)
from smlm_drift.estimators.common.motion import MIN_STEP_VARIANCE_NM2, checked_prior_pairs, drift_is_smooth
from smlm_drift.estimators.common.option import Option
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.plss.diagnostics import PlssDiagnostics
from smlm_drift.estimators.plss.track_groups import bridged_gap_frames, candidate_links
from smlm_drift.estimators.plss.track_rounds import (
    METHOD,
    TrackData,
    corrected_positions,
    regroup_rounds,
    track_uncertainty,
)
from smlm_drift.estimators.xcorr import first_pass as rcc_first_pass
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_plss_tracks"]

#: Groups consistent with one position are merged on blinking data: a mean on-time (from the
#: consecutive-frame links) below this many frames, auto's own boundary between blinking and revisited
#: sites (:data:`~smlm_drift.estimators.auto.AUTO_TRACKS_ON_TIME_FRAMES`).  On blinking filaments mean shift
#: cuts each filament into pieces, and joining the consistent ones took the thesis preset from 10.36 to
#: 5.96 nm, storm 0.873 to 0.711 nm, storm-3d 1.143 to 0.854 nm; on revisited DNA-PAINT sites it cost 4-7 %
#: (dna-paint 0.094 to 0.100 nm, dna-paint-3d 0.141 to 0.151 nm), where mean shift already finds the sites.
MERGE_ON_TIME_FRAMES = AUTO_TRACKS_ON_TIME_FRAMES
#: Default largest gap (frames) a track may bridge: blinking molecules are often off for a frame or two.
DEFAULT_MAX_GAP_FRAMES = 3
#: Default site radius in localization-precision units: track means of one site (precision sigma/sqrt(L))
#: lie well within it; neighbouring sites of an origami or nanocluster (10-20 nm apart) mostly do not.
SITE_RADIUS_SIGMAS = 1.0
#: Scale of the prior on the mean drift velocity: this many nm over the whole acquisition (see
#: ``velocity_std_nm`` of :func:`~smlm_drift.estimators.plss.track_solver.solve_track_drift`).
VELOCITY_PRIOR_NM = 1000.0
#: z: the tracks-and-sites model in z was measured against the SMSS z smoother on the tracks' lateral drift
#: (seed 1): storm-3d 1.41 vs 0.55 nm, dna-paint-3d 0.26 vs 0.23 nm, the storm preset with sites scattered
#: +-90 nm in z 15.5 nm vs (see benchmarks/results/three_d.md): sites merged in xy mix depths.  So z is the
#: smoother's (:data:`~smlm_drift.estimators.smss.z_axis.Z_LOCS_PER_BIN` localizations per bin), to this
#: tolerance (nm).
Z_TOL_NM = 0.1
#: Residual drift step assumed when linking on first-pass corrected positions (nm per frame).
RESIDUAL_STEP_NM = 2.0


def _z_drift(locs: LocalizationTable, lateral_nm: np.ndarray, frames: np.ndarray, first: DriftResult | None,
             links: np.ndarray, progress: Progress = None):
    """z after the lateral drift: the z smoother of the SMSS estimators (:mod:`~smlm_drift.estimators.smss.z_states`),
    started from the first pass's z when it has one, else from the smoother's coarse pass; the blinking
    events it leaves out are the tracks of the consecutive-frame `links`."""
    from smlm_drift.estimators.smss.bayes_defaults import blinking_events
    from smlm_drift.estimators.smss.z_axis import z_drift_after_lateral

    return z_drift_after_lateral(locs, lateral_nm=lateral_nm, frames=frames, events=blinking_events(len(locs), links),
                                 links=links, pre=first, tol_nm=Z_TOL_NM, progress=progress,
                                 phase=f"{METHOD}: z drift")


def _start(locs: LocalizationTable, first_pass: str | DriftResult, frames: np.ndarray,
           axes: tuple[str, ...], progress: Progress) -> tuple[np.ndarray, DriftResult | None]:
    """The drift removed before the first grouping, and the result it came from (None: nothing)."""
    if isinstance(first_pass, DriftResult):
        return first_pass.at(frames, axes=axes), first_pass
    if first_pass == "rcc" and len(frames) > 1:
        first = rcc_first_pass(locs, caller=METHOD, progress=progress)  # lateral: z starts from its own coarse pass
        return first.at(frames, axes=axes), first
    return np.zeros((len(frames), len(axes))), None


def _with_jumps(locs: LocalizationTable, first_pass: str | DriftResult, drift: np.ndarray, first: DriftResult | None,
                frames: np.ndarray, jumps: list, progress: Progress) -> tuple[np.ndarray, DriftResult | None]:
    """The lateral drift to start from with the stage `jumps`
    (:class:`~smlm_drift.estimators.common.jumps.StageJump`) in it: the RCC first pass run again on the
    localizations with the jumps taken out, the jumps added back (a given first pass, or none: the jumps
    added to it)."""
    step = jump_steps_nm(jumps, len(frames))
    if first_pass != "rcc" or first is None:
        return drift + step, first
    flat = apply_drift(locs, DriftResult(frames=frames, drift_nm=step, axes=("x", "y")), extrapolate="hold")
    again = rcc_first_pass(flat, caller=f"{METHOD} (stage bumps taken out)", progress=progress)
    return np.ascontiguousarray(again.at(frames, axes=("x", "y"))) + step, again


def _fixed_prior(lateral_prior: Sequence[tuple[float, int]] | None, step_std_nm: float | None
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """`lateral_prior` checked, as (step variance per axis in nm^2, order per axis); None if not given."""
    if lateral_prior is None:
        return None
    if step_std_nm is not None:
        raise ValueError("lateral_prior and step_std_nm both set the prior; pass only one of them")
    pairs = checked_prior_pairs(lateral_prior)
    return np.array([step**2 for step, _ in pairs]), np.array([order for _, order in pairs], dtype=np.int64)


def _prior_orders(*, step_std_nm: float | None, merged: bool, walk_agreed: bool) -> tuple[int, ...]:
    """The prior orders Whittle's likelihood chooses from: the random walk alone when `step_std_nm` fixes it,
    or on blinking data (groups `merged`) where links and segments agreed on one; else both.

    The links-against-segments test is one-sided: on revisited DNA-PAINT-like sites the links resolve almost
    no step per frame, so a smooth drift's ``q Delta`` lies far below the segments' ``M^2`` and reads as a
    random walk.  Trusting it there gave 13 of the 15 DNA-PAINT-like (smooth-drift) sets of benchmarks/robustness.py
    the random walk, erring up to 2.6x more (docs/algorithms.md, Tracks and sites, Prior).  On blinking filaments, whose
    links' ``q`` the noise biases upwards, it works as designed: allowing both there moved plss-tracks' std
    calibration on the thesis preset from 1.36 to 1.45 (outside [0.7, 1.4]).
    """
    if step_std_nm is not None or (merged and walk_agreed):
        return (1,)
    return (1, 2)


def _prior(data: TrackData, drift: np.ndarray, first: DriftResult | None, *, radius: float, sigma: float,
           step_std_nm: float | None, fixed: tuple[np.ndarray, np.ndarray] | None = None,
           corrected: np.ndarray | None = None, frame_order: FrameOrder | None = None,
           ) -> tuple[np.ndarray, bool, np.ndarray, np.ndarray]:
    """Starting step variance per axis, whether links and first-pass segments agree on a random walk, the
    velocity prior's std, and the consecutive-frame links (on the first-pass corrected positions) they were
    measured from (the step variance of `fixed`, the checked ``lateral_prior``, when given).

    The agreement (:func:`~smlm_drift.estimators.common.motion.drift_is_smooth` False) makes the random walk
    the only prior on blinking data (groups merged, :func:`_prior_orders`).  The mean drift velocity may carry
    the drift by up to ``VELOCITY_PRIOR_NM`` over the acquisition, or 3x what the first pass saw, whichever
    is larger.  `corrected` (:func:`corrected_positions`) and `frame_order` (the
    :class:`~smlm_drift.estimators.common.linking.FrameOrder` of `corrected`): when made already.
    """
    corrected = corrected_positions(data, drift) if corrected is None else corrected
    frame_order = FrameOrder(corrected, data.frame) if frame_order is None else frame_order
    links = frame_order.links(link_radius_nm=radius * 2, gap_frames=1)
    link_q = link_step_variance_nm2(corrected, data.frame, links, sigma_nm=sigma, floor_nm2=MIN_STEP_VARIANCE_NM2)
    q = np.full(data.pos.shape[1], float(step_std_nm) ** 2) if step_std_nm is not None else link_q.copy()
    if fixed is not None:
        q = fixed[0].copy()
    walk_agreed = drift_is_smooth(link_step_variance_nm2=float(np.mean(link_q[:2])), pre=first) is False
    span = max(data.n_frames - 1, 1)
    velocity_std = np.maximum(VELOCITY_PRIOR_NM, 3 * np.abs(drift[-1] - drift[0])) / span
    return q, walk_agreed, velocity_std, links


@options_contract(step_nm="step_std_nm")
def estimate_drift_plss_tracks(
    locs: LocalizationTable,
    *,
    link_radius_nm: Annotated[float | None, Option("Link radius", unit="nm", minimum=0.1, step=5.0)] = None,
    max_gap_frames: Annotated[int, Option("Largest gap in a track", unit="frames", minimum=1, maximum=1000)] = DEFAULT_MAX_GAP_FRAMES,
    site_radius_nm: Annotated[float | None, Option("Site radius", unit="nm", minimum=0.0, step=1.0)] = None,
    step_std_nm: Annotated[float | None, Option("Random-walk step per frame", unit="nm", minimum=0.001, step=0.5)] = None,
    first_pass: Annotated[Literal["rcc", "none"] | DriftResult, Option("First pass")] = "rcc",
    max_iter: Annotated[int, Option("Rounds (at most)", minimum=1, maximum=1000)] = 10,
    tol_nm: Annotated[float, Option("Convergence tolerance", unit="nm", minimum=0.001, step=0.05)] = 0.05,
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    soft_sites: Annotated[bool, Option("Share events among nearby sites")] = True,
    stage_bump_frames: Sequence[int] | None = None,
    lateral_prior: Sequence[tuple[float, int]] | None = None,
    progress: Progress = None,
) -> DriftResult:
    """Absolute drift from tracks (fiducials, long on-times, revisited sites): no cumulative error.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    link_radius_nm : float, optional
        Link radius on the first-pass-corrected positions (nm).  Default from the localization precision
        (:func:`~smlm_drift.estimators.common.linking.default_link_radius_nm` with a 2 nm residual step).
    max_gap_frames : int
        Links bridge up to this many frames (a molecule off for a few frames continues its track): the
        gaps the data show (track ends linked to track starts that many frames later more often than
        chance, :func:`~smlm_drift.estimators.plss.track_groups.bridged_gap_frames`; the result's
        ``bridged_gap_frames``), and only between tracks whose means are consistent with one position.
    site_radius_nm : float, optional
        Tracks whose mean positions lie within this distance of each other form one group (the same
        binding site revisited), provided the group stays compact (spread of its track means at most
        this radius: chains along a filament stay separate tracks).  Default 1 × the localization
        precision; 0 disables the merging.  On blinking data (mean on-time below ``MERGE_ON_TIME_FRAMES``)
        groups whose means are consistent with one position within two such radii are then merged too
        (:func:`~smlm_drift.estimators.plss.track_groups.merge_consistent_groups`; the result's
        ``parameters["merged_consistent_groups"]``).
    step_std_nm : float, optional
        Standard deviation of the random-walk prior per frame (nm).  Default learned from the data each
        round: Whittle maximum likelihood on the per-frame measurements (started from a method-of-moments
        value), choosing between a random walk and a smooth (integrated random walk) prior.
    first_pass : {"rcc", "none"} or DriftResult
        Drift removed before linking (so tracks and sites line up): an RCC estimate, nothing, or a given
        estimate (e.g. from another method).  It is only a starting point: grouping and estimation are
        iterated, so an error in it smaller than the link radius is corrected by the tracks that span it.
    max_iter : int
        Rounds of grouping and estimation (stops early when fewer than 1% of the localizations change
        group between rounds).
    tol_nm : float
        ... or when the RMS change of the drift between rounds is below this (nm) or below 5% of the site
        radius (too little to move localizations between groups).
    estimate_z : bool, optional
        Also estimate z (default: when the table has z): after the lateral drift and without changing it,
        by the z smoother of the SMSS estimators (:mod:`~smlm_drift.estimators.smss.z_states`), with the
        data's axial precision.
    soft_sites : bool
        Share every blinking event among the sites near it by how well its mean fits each, instead of
        giving it to one (:mod:`~smlm_drift.estimators.plss.soft_sites`; the result's
        ``parameters["soft_sites"]``); only where sites are grouped and not merged (DNA-PAINT-like data).
        For binding sites closer than about three localization precisions, where one event's mean often
        lies nearer a neighbour's group: on 14 dense nanocluster sets 0.85-1.66x the oracle -> 0.73-1.41x;
        the DNA-PAINT-like preset 0.094 -> 0.083 nm at about 1.3x the time (docs/algorithms.md, Soft sites).
        False: every event in one group.
    stage_bump_frames : sequence of int or of dict, optional
        Frames (the data's numbering) into which the stage jumped: the jumps are measured there instead of
        searched for (:func:`~smlm_drift.estimators.common.jumps.stage_jumps`); empty: no bumps.  Entries may
        be a result's ``parameters["stage_bumps"]`` items (``frame`` and ``vector_nm``): a jump no link
        crosses is then measured near that vector.  Default: found from the links.  The split-half error
        estimate gives its halves the full data's, with their vectors (half the links miss some bumps, and a
        half that does not follow one errs by it).
    lateral_prior : sequence of (float, int), optional
        The prior of x and of y, used as given instead of learned: per axis its step std per frame (nm)
        and its order (1: random walk, 2: smooth, an integrated random walk), as in the result's
        ``parameters["step_std_nm"]`` and ``parameters["prior_order"]``.  Not with `step_std_nm`.  The
        split-half error estimate gives its halves the full data's: a half learns from half the
        localizations, and on a field that shakes from frame to frame it learned a prior too stiff to
        follow the shake that the full data's prior follows.
    progress : callable(done, total[, phase]), optional
        Called after each round; raise from it to cancel.

    Returns
    -------
    DriftResult
        Every frame from first to last, ``d(first) = 0``; ``std_nm`` from the per-frame information of
        the grouped localizations.  Diagnostics (:class:`~smlm_drift.estimators.plss.PlssDiagnostics`):
        the groups, rounds run, groups used, grouped fraction, per-round drift change.
        ``parameters["stage_bumps"]``: the stage bumps found and followed (frame, size in nm;
        :mod:`~smlm_drift.estimators.common.jumps`).

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    Notes
    -----
    When fewer than 5 % of the frames have tracked localizations, the first-pass drift is returned with
    a warning.

    References
    ----------
    Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
    MSc thesis, Delft University of Technology (2022), §6-2 (longer-range information for PLSS).
    """
    start = time.perf_counter()
    axes = estimation_axes(locs, estimate_z)
    validate_count(max_gap_frames=max_gap_frames, max_iter=max_iter)
    validate_positive(tol_nm=tol_nm)
    if not isinstance(first_pass, DriftResult) and first_pass not in ("rcc", "none"):
        raise ValueError(f"first_pass must be 'rcc', 'none' or a DriftResult, got {first_pass!r}")
    sigma = median_uncertainty_nm(locs)
    radius = default_link_radius_nm(sigma_nm=sigma, step_nm=RESIDUAL_STEP_NM) if link_radius_nm is None else link_radius_nm
    validate_positive(link_radius_nm=radius)
    site_radius = SITE_RADIUS_SIGMAS * sigma if site_radius_nm is None else float(site_radius_nm)
    if not site_radius >= 0:
        raise ValueError(f"site_radius_nm must be >= 0, got {site_radius_nm}")
    if step_std_nm is not None:
        validate_positive(step_std_nm=step_std_nm)
    fixed = _fixed_prior(lateral_prior, step_std_nm)
    known_bumps = bump_frame_indices(stage_bump_frames, first_frame=locs.first_frame)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    sig = locs.uncertainty_nm if locs.uncertainty_nm is not None else np.full(len(locs), sigma)
    weights = 1.0 / np.maximum(sig, 1e-3) ** 2
    lateral = ("x", "y")
    data = TrackData(pos=locs.positions_nm(lateral), frame=locs.frame, frame_index=locs.frame - frames[0],
                      n_frames=len(frames), weights=[weights, weights])
    drift, first = _start(locs, first_pass, frames, axes, progress)
    drift = np.ascontiguousarray(drift[:, :2])
    report(progress, 0, max(int(max_iter), 1), f"{METHOD}: step prior from links")
    # the prior's links and the first round's candidates link the same corrected positions: sorted once
    corrected = corrected_positions(data, drift)
    frame_order = FrameOrder(corrected, data.frame)
    q, walk_agreed, velocity_std, links = _prior(data, drift, first, radius=radius, sigma=sigma, step_std_nm=step_std_nm,
                                            fixed=fixed, corrected=corrected, frame_order=frame_order)
    report(progress, 0, max(int(max_iter), 1), f"{METHOD}: stage bumps")
    # measured on the uncorrected positions: the first pass spread each jump over its segment, so the
    # corrected ones show only part of it (the drift's own motion over the windows is a few nm at most)
    found = stage_jumps(data.pos, data.frame_index, links, n_frames=data.n_frames, sigma_nm=sigma,
                        at_frames=known_bumps, near_nm=bump_vectors_nm(stage_bump_frames, first_frame=locs.first_frame))
    if found:  # the first pass again without the jumps (they blur its segments), the jumps added back
        drift, first = _with_jumps(locs, first_pass, drift, first, frames, found, progress)
        corrected = corrected_positions(data, drift)
        frame_order = FrameOrder(corrected, data.frame)
        q, walk_agreed, velocity_std, links = _prior(data, drift, first, radius=radius, sigma=sigma,
                                                step_std_nm=step_std_nm, fixed=fixed, corrected=corrected,
                                                frame_order=frame_order)
    jumps = [[j.frame for j in found] for _ in lateral]
    # mean on-time from the consecutive-frame links (geometric on-times), the measure of auto's rule; no site
    # radius: tracks alone, nothing merged
    merge = site_radius > 0 and 1.0 / (1.0 - min(len(links) / max(len(locs), 1), 0.999)) < MERGE_ON_TIME_FRAMES
    soft = bool(soft_sites) and site_radius > 0 and not merge
    orders = _prior_orders(step_std_nm=step_std_nm, merged=merge, walk_agreed=walk_agreed)
    order = np.ones(len(lateral), dtype=np.int64) if fixed is None else fixed[1].copy()
    report(progress, 0, max(int(max_iter), 1), f"{METHOD}: gaps worth bridging")
    # one linking for the gaps' count and the first round's tracks (the same positions)
    candidates = candidate_links(corrected, data.frame, link_radius_nm=radius,
                                 max_gap_frames=int(max_gap_frames),
                                 checkpoint=lambda done, total: report(progress, done, total,
                                                                       f"{METHOD}: gaps worth bridging"),
                                 frame_order=frame_order)
    del frame_order
    gap = bridged_gap_frames(corrected, data.frame, link_radius_nm=radius,
                             max_gap_frames=int(max_gap_frames), links=candidates)
    del corrected
    group, rounds, changes = regroup_rounds(
        data, drift, q, order, orders, velocity_std, radius=radius, site_radius=site_radius, sigma=sigma,
        max_gap_frames=gap, max_iter=int(max_iter), jumps=jumps, tol_nm=tol_nm,
        learn_prior=step_std_nm is None and fixed is None, progress=progress, first_links=candidates,
        merge_consistent=merge, soft=soft)
    # no solve ran (too few frames tracked: the first pass returned, with a warning): the tracks' information
    # is not this trace's, so no std is claimed for it, as the first pass (cross-correlation) claims none
    # (0 +- 0.13 nm was reported for an unmeasured zero drift: QA)
    first_returned = not changes
    std = None if first_returned else track_uncertainty(data, group, q, order)
    z_parameters: dict = {}
    if "z" in axes:
        report(progress, int(max_iter), int(max_iter), f"{METHOD}: z drift")
        z = _z_drift(locs, drift, frames, first, links, progress)
        drift = np.column_stack([drift, z.drift_nm])
        std = None if std is None else np.column_stack([std, z.std_nm])
        z_parameters = z.parameters
    drift -= drift[0]
    used = group >= 0 if group is not None else np.zeros(len(locs), bool)
    return DriftResult(
        frames=frames, drift_nm=drift, axes=axes, std_nm=std, method=METHOD,
        parameters={"link_radius_nm": float(radius), "max_gap_frames": int(max_gap_frames), "bridged_gap_frames": gap,
                    "site_radius_nm": site_radius, "merged_consistent_groups": bool(merge),
                    "soft_sites": soft,
                    "step_std_nm": [float(np.sqrt(v)) for v in q],
                    "prior_order": [int(o) for o in order],
                    "stage_bumps": stage_bumps_parameters(found, frames),
                    "first_pass": first_pass if isinstance(first_pass, str) else first_pass.method,
                    "first_pass_segment_frames": None if first is None else first.parameters.get("segment_frames"),
                    "max_iter": int(max_iter), "tol_nm": float(tol_nm), "estimate_z": "z" in axes,
                    "first_pass_returned": first_returned, **z_parameters},
        diagnostics=PlssDiagnostics(groups=group, n_groups=count_distinct(group[used]),
                                    grouped_fraction=float(used.mean()), rounds=rounds, drift_change_nm=changes),
        seconds=time.perf_counter() - start, frame_origin=locs.frame_origin,
    )
