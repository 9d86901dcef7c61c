"""``auto``'s combination of its two candidates where both ran with a split-half error (``quality=True``).

Where ``auto`` runs smss-bayes and plss-tracks on the same data, each with its split-half error ``E``
(:mod:`~smlm_drift.estimators.quality.split_half`), keeping only the one with the smaller error throws away
information: their errors are only partly correlated (rms correlation against the truth 0.11-0.44 on the
robustness sweep, median 0.25), and the inverse-variance combination ``w_s d_s + w_p d_p``,
``w ∝ E^-2``, is more accurate than either.  Measured (``benchmarks/ensemble.py``, the 20 configurations of
``benchmarks/robustness.py``): 0.77-0.98x the better method's RMSE on every configuration, where picking the
smaller split-half error came out up to 1.27-1.38x it (the two errors' estimates are too close to order
the methods rightly every time).  Where the two errors are far apart (``COMBINE_WITHIN``), the better one is
kept alone.  The weights use the estimates as ``auto`` compares them
(:data:`~smlm_drift.estimators.auto.SPLIT_HALF_WEIGHT`); z, where both have a z error estimate, has its own.

The std and the error estimate are those of the combination with the candidates' errors correlated by
``ERROR_CORRELATION`` (their calibrated stds and split-half errors).  The FRC after the correction is measured
again on the combined trace.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.table import LocalizationTable

__all__ = ["combine_candidates", "combine_auto_candidates", "combination_weights", "COMBINED", "COMBINE_WITHIN",
           "ERROR_CORRELATION"]

#: The method name of a combination.
COMBINED = "smss-bayes + plss-tracks"
#: The candidates are combined only where their (weighed) split-half errors are within this factor of each
#: other; beyond it the one with the smaller error is kept.  Measured: on the simulation presets (seed 1) the
#: errors differ by 1.66-2.4x and the combination came out 0.96-1.10x the better method (thesis 3.371 against
#: 3.072 nm, dna-paint 0.103 against 0.094 nm, storm 0.244 against 0.228 nm); on the robustness sweep the sets
#: where picking erred (up to 1.38x the better) have errors within 1.54x, and the two sets beyond 1.6x lose
#: nothing by the pick (their better method has the smaller error).
COMBINE_WITHIN = 1.6
#: Correlation of the two candidates' errors assumed for the combination's std and error estimate: the median
#: over the robustness sweep of their errors' correlation against the truth (benchmarks/results/ensemble.md).
ERROR_CORRELATION = 0.25


def combination_weights(errors_nm: Mapping[str, float]) -> dict[str, float]:
    """Inverse-variance weights (summing to 1) of candidates with split-half errors `errors_nm` (nm, > 0)."""
    inverse = {name: 1.0 / max(float(e), 1e-12) ** 2 for name, e in errors_nm.items()}
    total = sum(inverse.values())
    return {name: v / total for name, v in inverse.items()}


def _combined_error(weights: Mapping[str, float], errors: Mapping[str, np.ndarray | float]):
    """sqrt(sum_ij w_i w_j rho_ij e_i e_j) with rho_ii = 1, rho_ij = ERROR_CORRELATION (elementwise)."""
    names = list(weights)
    total = 0.0
    for a in names:
        for b in names:
            rho = 1.0 if a == b else ERROR_CORRELATION
            total = total + weights[a] * weights[b] * rho * np.asarray(errors[a]) * np.asarray(errors[b])
    return np.sqrt(total)


def combine_candidates(locs: LocalizationTable, results: Mapping[str, DriftResult], *,
                       weigh: Callable[[str, float], float], frc: Callable[[LocalizationTable], float | None],
                       began: float) -> DriftResult | None:
    """The combination of `results` (candidate -> its estimate with ``quality``), or None when it is not made:
    a candidate without a split-half error (or only a lower bound), errors further apart than
    ``COMBINE_WITHIN``, or traces on other frames or axes.

    Parameters
    ----------
    locs : LocalizationTable
        The data the candidates were estimated on (for the FRC after the combined correction).
    results : mapping of str to DriftResult
        The candidates' results, each with its quality report (``quality=True``).
    weigh : callable(name, error_nm) -> float
        The error as ``auto`` compares it (its ``SPLIT_HALF_WEIGHT``).
    frc : callable(LocalizationTable) -> float or None
        The FRC resolution (nm) of a table.
    began : float
        ``time.perf_counter()`` when ``auto`` started (for ``total_seconds``).
    """
    first = next(iter(results.values()))
    for r in results.values():
        q = r.quality
        if q is None or q.rmse_estimate_nm is None or not np.isfinite(q.rmse_estimate_nm) or q.rmse_estimate_nm <= 0 \
                or q.rmse_estimate_is_lower_bound or r.std_nm is None:
            return None
        if r.axes != first.axes or not np.array_equal(r.frames, first.frames):
            return None
    weighed = {n: weigh(n, r.quality.rmse_estimate_nm) for n, r in results.items()}
    if max(weighed.values()) > COMBINE_WITHIN * min(weighed.values()):
        return None
    lateral = combination_weights(weighed)
    z_known = "z" in first.axes and all(r.quality.rmse_estimate_z_nm for r in results.values())
    z_weights = combination_weights({n: weigh(n, r.quality.rmse_estimate_z_nm) for n, r in results.items()}) \
        if z_known else lateral
    columns = {j: (z_weights if axis == "z" else lateral) for j, axis in enumerate(first.axes)}
    drift = np.zeros_like(first.drift_nm, dtype=float)
    std = np.zeros_like(first.drift_nm, dtype=float)
    for j, weights in columns.items():
        drift[:, j] = sum(weights[n] * r.drift_nm[:, j] for n, r in results.items())
        std[:, j] = _combined_error(weights, {n: r.std_nm[:, j] for n, r in results.items()})
    drift -= drift[0]
    rmse = float(_combined_error(lateral, {n: r.quality.rmse_estimate_nm for n, r in results.items()}))
    rmse_z = float(_combined_error(z_weights, {n: r.quality.rmse_estimate_z_nm for n, r in results.items()})) \
        if z_known else None
    seconds = float(sum(r.seconds for r in results.values()))
    combined = DriftResult(frames=first.frames, drift_nm=drift, axes=first.axes, std_nm=std, method=COMBINED,
                           parameters={"auto": COMBINED, "weights": {n: float(w) for n, w in lateral.items()},
                                       **({"weights_z": {n: float(w) for n, w in z_weights.items()}}
                                          if z_known else {}),
                                       "candidates": {n: dict(r.parameters) for n, r in results.items()}},
                           seconds=seconds, frame_origin=first.frame_origin)
    after = frc(apply_drift(locs, combined, extrapolate="hold"))
    warnings_seen: list[str] = []
    for r in results.values():
        warnings_seen += [w for w in r.quality.warnings if w not in warnings_seen]
    errors = ", ".join(f"{n} {r.quality.rmse_estimate_nm:#.3g} nm" for n, r in results.items())
    factors = ", ".join(f"{n}'s error x {weigh(n, 1.0):.2f}" for n in results if weigh(n, 1.0) != 1.0)
    share = ", ".join(f"{n} {w:.2f}" for n, w in lateral.items())
    quality = dataclasses.replace(
        first.quality, method=COMBINED, seconds=seconds,
        auto_reason=f"split-half errors {errors}{f' ({factors})' if factors else ''}: both kept, weighed by "
                    f"their inverse squares ({share})",
        rmse_estimate_nm=rmse, rmse_estimate_z_nm=rmse_z, mean_std_nm=float(np.sqrt(np.mean(std[:, [
            j for j, a in enumerate(first.axes) if a != "z"]] ** 2))),
        std_calibration_factor=None, std_calibration_factor_z=None,
        frc_resolution_nm={"before": first.quality.frc_resolution_nm.get("before"), "after": after},
        warnings=tuple(warnings_seen), total_seconds=time.perf_counter() - began)
    return combined.replace(quality=quality)


def combine_auto_candidates(locs: LocalizationTable, results: Mapping[str, DriftResult], *,
                            began: float | None = None) -> DriftResult | None:
    """:func:`combine_candidates` as ``auto`` calls it: the errors weighed as its pick weighs them
    (:func:`~smlm_drift.estimators.auto.weighed_error`), the FRC the quality report's."""
    from smlm_drift.estimators.auto import weighed_error
    from smlm_drift.estimators.quality.report import frc_nm

    return combine_candidates(locs, results, began=time.perf_counter() if began is None else began, frc=frc_nm,
                              weigh=weighed_error)
