"""The RCC first pass that other estimators start from, with its warnings passed on under their name."""

from __future__ import annotations

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.messages import relay_warnings
from smlm_drift.estimators.common.progress import Progress, prefixed
from smlm_drift.estimators.xcorr.estimators import estimate_drift_rcc
from smlm_drift.estimators.xcorr.pair_solver import NO_CORRELATION
from smlm_drift.table import LocalizationTable

__all__ = ["first_pass"]


def first_pass(locs: LocalizationTable, *, caller: str, estimate_z: bool = False,
               max_pair_separation_segments: int | None = None, progress: Progress = None) -> DriftResult | None:
    """RCC drift estimate with its defaults, as the starting point of the method named `caller`.

    Returns None when the data span a single frame (nothing to correlate).  Every warning of the pass is
    issued again as ``"{caller}: first pass (rcc): ..."``: the user asked for `caller`, and its start may
    be poor for the reason the warning gives (where no pair correlates, restated: the caller starts from zero,
    it does not return zero).  Its progress is reported as ``"{caller}: first pass: rcc: ..."``.
    """
    if locs.last_frame == locs.first_frame:
        return None

    def in_callers_terms(message: str) -> str:
        # the pass's "returned as zero" is not the caller's result: it starts from zero and measures its own
        if message.startswith(NO_CORRELATION):
            return (f"{NO_CORRELATION}, so {caller} starts from zero drift and searches its own window around it; "
                    "on data this sparse check its result (quality=True / --report gives its split-half error) or "
                    "use another method")
        return message

    with relay_warnings(f"{caller}: first pass (rcc)", rewrite=in_callers_terms):
        return estimate_drift_rcc(locs, estimate_z=estimate_z, max_pair_separation_segments=max_pair_separation_segments,
                                  progress=prefixed(progress, f"{caller}: first pass"))
