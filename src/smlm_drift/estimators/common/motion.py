"""What kind of drift the data show before estimating it: a random walk or smooth on the scale of frames.

Two views of the motion: consecutive-frame links give a per-frame step variance ``q`` (sensitive to fast
random-walk drift, but biased upwards by the noise correction when the steps are small); a first-pass
estimate's segments give the mean squared change ``M^2`` over their spacing ``Delta``.  If the links
agree with the segments (``q Delta <= LINKS_AGREE x M^2``) the drift is a random walk down to single
frames; otherwise the links saw noise and the drift is smooth on the segment scale.

smss-bayes sizes its bins by it.  The test is one-sided: a smooth drift whose links resolve almost no step
per frame (DNA-PAINT-like precision) also gives ``q Delta`` far below ``M^2`` and reads as a random walk,
which is why plss-tracks restricts its prior by it on blinking data only (docs/algorithms.md, Tracks and
sites, Prior).
"""

from __future__ import annotations

import numpy as np

from smlm_drift.drift import DriftResult

__all__ = ["segment_motion", "drift_is_smooth", "checked_prior_pairs", "walk_of_window_means_nm2", "LINKS_AGREE",
           "MIN_STEP_VARIANCE_NM2"]

#: Links and segments agree on a random walk when ``q Delta`` is at most this many times ``M^2``.
LINKS_AGREE = 2.0
#: Floor of a random-walk step variance (nm^2 per frame or bin): keeps the systems definite for still samples.
MIN_STEP_VARIANCE_NM2 = 1e-6


def walk_of_window_means_nm2(step_variance_nm2: float, *, window_frames: float) -> float:
    """The random walk per frame (nm^2) whose means over consecutive windows of `window_frames` frames (bins,
    segments) step by `step_variance_nm2`: those means differ by ``q (2 W^2 + 1) / (3 W)`` in variance, so
    ``q = 3 W s^2 / (2 W^2 + 1)``."""
    w = float(window_frames)
    return float(step_variance_nm2) * 3 * w / (2 * w * w + 1)


def segment_motion(pre: DriftResult | None) -> tuple[float, float]:
    """Mean squared drift change between a first pass's segments (nm^2, mean over x and y) and their mean
    spacing (frames); ``(nan, nan)`` without segments in its diagnostics (a result of the cross-correlation
    family with at least 3 segments)."""
    centres = getattr(pre.diagnostics, "segment_centres", None) if pre is not None else None
    if centres is None or len(centres) < 3:
        return float("nan"), float("nan")
    centres = np.asarray(centres, float)
    change = np.diff(pre.at(centres)[:, :2], axis=0)
    return float(np.mean(change**2)), float(np.mean(np.diff(centres)))


def drift_is_smooth(*, link_step_variance_nm2: float, pre: DriftResult | None) -> bool | None:
    """True when the links see more motion than the segments allow (smooth drift), False when they agree
    (random walk), None without segments to compare with."""
    m2, spacing = segment_motion(pre)
    if not np.isfinite(m2):
        return None
    return bool(link_step_variance_nm2 * spacing > LINKS_AGREE * m2)


def checked_prior_pairs(lateral_prior) -> list[tuple[float, int]] | None:
    """The ``lateral_prior`` option of plss-tracks and smss-bayes checked: two ``(step_std_nm, order)`` pairs,
    for x and y, each step > 0 and finite, each order 1 (random walk) or 2 (smooth); None when not given.
    Raises ValueError naming the option, what it takes and the value given."""
    if lateral_prior is None:
        return None
    try:
        pairs = [(float(step), int(order)) for step, order in lateral_prior]
    except (TypeError, ValueError):
        raise ValueError(f"lateral_prior must be two (step_std_nm, order) pairs, for x and y; got {lateral_prior!r}"
                         ) from None
    if len(pairs) != 2 or not all(np.isfinite(step) and step > 0 and order in (1, 2) for step, order in pairs):
        raise ValueError(f"lateral_prior must be two (step_std_nm > 0, order 1 or 2) pairs, for x and y; got "
                         f"{lateral_prior!r}")
    return pairs
