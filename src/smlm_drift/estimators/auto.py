"""What ``method="auto"`` runs on a table, decided from measured properties of the data."""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from smlm_drift.estimators.common.defaults import median_uncertainty_nm
from smlm_drift.estimators.common.linking import default_link_radius_nm, link_frames
from smlm_drift.table import LocalizationTable

__all__ = ["resolve_auto", "explain_auto", "auto_candidates", "pick_by_split_half", "estimated_on_time_frames",
           "AUTO_TRACKS_ON_TIME_FRAMES", "AUTO_SMSS_BAYES_MAX_LOCS", "SPLIT_HALF_WEIGHT", "ON_TIME_SAMPLE_LOCS",
           "weighed_error"]

#: Mean on-time (frames) from which tracks carry the most information (DNA-PAINT, beads): plss-tracks.
AUTO_TRACKS_ON_TIME_FRAMES = 3.0
#: Largest table the Bayesian SMSS smoother is chosen for by ``auto`` (its cost grows with the states).
AUTO_SMSS_BAYES_MAX_LOCS = 2_000_000
#: Drift step (nm per frame) assumed for the link radius of the on-time estimate.
ON_TIME_STEP_NM = 5.0
#: Factors on the candidates' split-half errors before ``auto`` compares them.  On clustered data
#: smss-bayes's halves share more of its error (the density both build from the same blurred sites), so its
#: split-half error reads lower against the truth than plss-tracks' does: its ratio to the truth is
#: 0.72-0.89x plss-tracks' on four of the sweep's five dense-nanocluster sets (1.04x on the fifth; median 1.02x
#: over all 20 sets, benchmarks/results/robustness.json).  Measured on that sweep with smss-bayes's smoothed
#: lateral bins: a weight of 1 / 0.9 keeps auto within 1.20x of the better method on all 20 sets; 1 / 0.85
#: (the weight before that smoothing) 1.24x (it kept plss-tracks where smss-bayes had become better), 1 / 0.95
#: and 1 1.40x (smss-bayes picked on blinking filaments where plss-tracks is better).
SPLIT_HALF_WEIGHT = {"smss-bayes": 1.0 / 0.9}


#: Tables larger than this measure the on-time on a sample of frame pairs of about this many localizations.
ON_TIME_SAMPLE_LOCS = 200_000


def estimated_on_time_frames(locs: LocalizationTable) -> float:
    """Mean on-time (frames) from the fraction ``f`` of localizations linked to the next frame: for
    geometric on-times, ``1 / (1 - f)``.

    Above ``ON_TIME_SAMPLE_LOCS`` localizations ``f`` is measured on every ``m``-th frame and the frame after
    it (``m >= 3``, so that the pairs do not chain; about ``ON_TIME_SAMPLE_LOCS`` localizations): the links
    from frames ``k`` to ``k + 1`` per localization in frames ``k``, the same fraction in expectation.  On the
    dna-paint preset (0.9 M localizations) linking all of them took ~0.3-0.5 s of auto's ~2 s.
    """
    if len(locs) < 2:
        return 1.0
    radius = default_link_radius_nm(sigma_nm=median_uncertainty_nm(locs), step_nm=ON_TIME_STEP_NM)
    frame, positions = locs.frame, locs.positions_nm(("x", "y"))
    stride = int(np.ceil(2 * len(locs) / ON_TIME_SAMPLE_LOCS))
    if stride < 3:
        links = link_frames(positions, frame, link_radius_nm=radius)
        linked = len(links) / len(locs)
    else:
        start = frame % stride == 0
        sample = np.flatnonzero(start | (frame % stride == 1))
        links = link_frames(positions[sample], frame[sample], link_radius_nm=radius)
        linked = len(links) / max(int(np.count_nonzero(start)), 1)
    return 1.0 / (1.0 - min(linked, 0.999))


def explain_auto(locs: LocalizationTable) -> tuple[str, str]:
    """The method ``auto`` runs on this data and what decided it, from the benchmarks
    (benchmarks/results/comparison.md):

    - long on-times (tracks, revisited DNA-PAINT sites, beads; mean on-time >= 3 frames): ``plss-tracks``;
    - otherwise ``smss-bayes`` up to 2 M localizations (best on fast and smooth drift of blinking data);
    - larger tables, and a single frame: ``rcc`` (fast at any size).

    Returns
    -------
    (method, reason)
        The method's name and a sentence with the measured property that decided.
    """
    if locs.last_frame == locs.first_frame:
        return "rcc", "a single frame"
    on_time = estimated_on_time_frames(locs)
    if on_time >= AUTO_TRACKS_ON_TIME_FRAMES:
        return "plss-tracks", (f"mean on-time {on_time:.2g} frames (from consecutive-frame links) >= "
                               f"{AUTO_TRACKS_ON_TIME_FRAMES:g}: tracks carry the most information")
    if len(locs) <= AUTO_SMSS_BAYES_MAX_LOCS:
        return "smss-bayes", (f"mean on-time {on_time:.2g} frames < {AUTO_TRACKS_ON_TIME_FRAMES:g} (blinking) and "
                              f"{len(locs):,} localizations <= {AUTO_SMSS_BAYES_MAX_LOCS:,}")
    return "rcc", f"{len(locs):,} localizations > {AUTO_SMSS_BAYES_MAX_LOCS:,}: the fast method"


def auto_candidates(locs: LocalizationTable) -> tuple[str, ...]:
    """The methods ``auto`` with ``quality=True`` compares by their split-half error: plss-tracks and
    smss-bayes up to ``AUTO_SMSS_BAYES_MAX_LOCS`` localizations over more than one frame; otherwise only the
    rule's choice (:func:`explain_auto`).

    Either can win on any kind of data (benchmarks/results/robustness.md: revisited sites, dense
    nanoclusters, background, stage bumps, and blinking filaments with background, where the on-time rule's
    smss-bayes was 1.5-1.6x worse than plss-tracks on two of five configurations), and their split-half
    errors order them rightly on every preset and comparison set (benchmarks/results/quality_presets.md)."""
    if locs.last_frame > locs.first_frame and len(locs) <= AUTO_SMSS_BAYES_MAX_LOCS:
        return ("plss-tracks", "smss-bayes")
    return (explain_auto(locs)[0],)


def weighed_error(method: str, error_nm: float) -> float:
    """A candidate's split-half error (nm) as ``auto`` compares and combines them (``SPLIT_HALF_WEIGHT``)."""
    return error_nm * SPLIT_HALF_WEIGHT.get(method, 1.0)


def pick_by_split_half(errors_nm: dict[str, float | None], *, lower_bounds: Collection[str] = (),
                       no_drift: Collection[str] = ()) -> tuple[str, str]:
    """The candidate with the smallest split-half error (nm), each weighed by ``SPLIT_HALF_WEIGHT``, and
    the reason in words.  Candidates without an error estimate lose to those with one, and those whose
    estimate is only a lower bound (`lower_bounds`: a prior stiffer than the links' steps,
    ``DriftQuality.rmse_estimate_is_lower_bound``) to those whose estimate is not: on real beads
    smss-bayes's stiff prior erred 3.8 nm against the beads' mean trajectory where its halves agreed to
    0.46 nm, and plss-tracks erred 1.5 nm.  A candidate that returned no drift at all (`no_drift`: a trace
    of zeros, its fallback where it could not measure one — its halves return zeros too, so their split-half
    error of 0 says nothing) counts as one without an estimate."""
    known = {m: e for m, e in errors_nm.items() if e is not None and m not in no_drift}
    if not known:
        name = next((m for m in errors_nm if m not in no_drift), next(iter(errors_nm)))
        return name, f"no candidate has a split-half error; {name} by the on-time rule"
    weighed = {m: weighed_error(m, e) for m, e in known.items()}
    bounded = {m for m in known if m in lower_bounds}
    name = min(weighed, key=lambda m: (m in bounded and len(bounded) < len(known), weighed[m]))
    # '#': 3 significant digits kept (1.00 nm, not 1 nm)
    parts = [", ".join(f"{m} {known[m]:#.3g} nm" for m in sorted(known, key=weighed.get) if m not in bounded)]
    parts += [f"{m}'s {known[m]:#.3g} nm is only a lower bound: its prior is stiffer than the links' steps"
              for m in sorted(bounded)]
    weights = ", ".join(f"{m}'s error x {w:.2f}" for m, w in SPLIT_HALF_WEIGHT.items()
                        if m in known and len(known) > 1)
    if weights:
        parts.append(f"compared with {weights}")
    parts += [f"{m} returned no drift (a trace of zeros: it could not measure one)" for m in errors_nm if m in no_drift]
    return name, f"smallest split-half error of the candidates ({'; '.join(p for p in parts if p)})"


def resolve_auto(locs: LocalizationTable) -> str:
    """The method ``auto`` runs on this data (see :func:`explain_auto` for the rule and the reason)."""
    return explain_auto(locs)[0]
