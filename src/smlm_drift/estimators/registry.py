"""The registry of estimators behind ``estimate_drift(locs, method=...)``."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.cross_correlation import estimate_drift_dcc, estimate_drift_mcc, estimate_drift_rcc
from smlm_drift.estimators.plss import estimate_drift_plss
from smlm_drift.estimators.plss_tracks import estimate_drift_plss_tracks
from smlm_drift.estimators.smss import estimate_drift_smss1d, estimate_drift_smss2d
from smlm_drift.estimators.smss_bayes import estimate_drift_smss_bayes
from smlm_drift.table import LocalizationTable

__all__ = ["METHODS", "estimate_drift", "method_options", "resolve_auto", "OptionSpec"]

#: name -> estimator function ``f(locs, *, options..., progress=None) -> DriftResult``.
METHODS: dict[str, Callable[..., DriftResult]] = {
    "dcc": estimate_drift_dcc,
    "mcc": estimate_drift_mcc,
    "rcc": estimate_drift_rcc,
    "plss": estimate_drift_plss,
    "plss-tracks": estimate_drift_plss_tracks,
    "smss1d": estimate_drift_smss1d,
    "smss2d": estimate_drift_smss2d,
    "smss-bayes": estimate_drift_smss_bayes,
}

#: Methods whose diagnostics carry links (row-index pairs) the viewer can draw.
LINKING_METHODS = ("plss",)


@dataclass(frozen=True)
class OptionSpec:
    """One option of an estimator, for command lines and widgets."""

    name: str
    default: Any
    annotation: str


def method_options(method: str) -> list[OptionSpec]:
    """Options of an estimator (everything but the table and ``progress``)."""
    func = METHODS[_check_method(method)]
    out = []
    for name, p in inspect.signature(func).parameters.items():
        if p.kind is inspect.Parameter.KEYWORD_ONLY and name != "progress":
            out.append(OptionSpec(name=name, default=p.default, annotation=str(p.annotation)))
    return out


def _check_method(method: str) -> str:
    if method == "auto" or method in METHODS:
        return method
    raise ValueError(f"method must be 'auto' or one of {sorted(METHODS)}, got {method!r}")


#: Mean on-time (frames) from which tracks carry the most information (DNA-PAINT, beads): plss-tracks.
AUTO_TRACKS_ON_TIME_FRAMES = 3.0
#: Largest table the Bayesian SMSS smoother is chosen for by ``auto`` (its cost grows with the states).
AUTO_SMSS_BAYES_MAX_LOCS = 2_000_000


def estimated_on_time_frames(locs: LocalizationTable) -> float:
    """Mean on-time from the fraction ``f`` of localizations linked to the next frame: for geometric
    on-times, ``1 / (1 - f)``."""
    from smlm_drift.estimators.defaults import median_uncertainty_nm
    from smlm_drift.estimators.linking import default_link_radius_nm, link_frames

    if len(locs) < 2:
        return 1.0
    radius = default_link_radius_nm(sigma_nm=median_uncertainty_nm(locs), step_nm=5.0)
    links = link_frames(locs.positions_nm(("x", "y")), locs.frame, link_radius_nm=radius)
    linked = min(len(links) / len(locs), 0.999)
    return 1.0 / (1.0 - linked)


def resolve_auto(locs: LocalizationTable) -> str:
    """The method ``auto`` runs on this data, from the benchmarks (benchmarks/results/comparison.md):

    - long on-times (tracks, revisited DNA-PAINT sites, beads; mean on-time >= 3 frames): ``plss-tracks``;
    - otherwise ``smss-bayes`` up to 2 M localizations (best on fast and smooth drift of blinking data);
    - larger tables: ``rcc`` (fast at any size).
    """
    if locs.last_frame == locs.first_frame:
        return "rcc"
    if estimated_on_time_frames(locs) >= AUTO_TRACKS_ON_TIME_FRAMES:
        return "plss-tracks"
    if len(locs) <= AUTO_SMSS_BAYES_MAX_LOCS:
        return "smss-bayes"
    return "rcc"


def estimate_drift(
    locs: LocalizationTable,
    *,
    method: str = "auto",
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> DriftResult:
    """Estimate the drift of `locs` with the named method.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    method : str
        ``"auto"`` (the best method for this data, see :func:`resolve_auto`) or
        one of ``METHODS``.
    progress : callable(done, total), optional
        Progress callback; raise from it to cancel.
    **options
        Options of the chosen method (see its function, e.g.
        :func:`estimate_drift_rcc`); unknown names raise ``ValueError``.

    Returns
    -------
    DriftResult
        Drift of every frame from the first to the last, ``d(first) = 0``.
    """
    name = _check_method(method)
    if name == "auto":
        name = resolve_auto(locs)
    allowed = {o.name for o in method_options(name)}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for method {name!r}; its options are {sorted(allowed)}")
    result = METHODS[name](locs, progress=progress, **options)
    if method == "auto":
        result = result.replace(parameters={**result.parameters, "auto": name})
    return result
