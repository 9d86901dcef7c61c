"""Assemble the quality report of an estimate (:class:`~smlm_drift.quality.DriftQuality`).

``estimate_drift(..., quality=True)`` runs the method again on two halves of the blinking events
(:func:`~smlm_drift.estimators.quality.split_half.split_half_error`), multiplies the method's std by the
calibration factor measured there (when it exceeds 1), and measures the FRC resolution before and after
the correction; with ``quality=False`` the report holds the cheap facts, the method's std as it is and the
warnings only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.errors import DataSufficiencyWarning
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.quality.shared_error import (
    SEGMENT_METHODS,
    link_step_variance_nm2,
    unresolved_drift_nm,
    walk_step_variance_nm2,
)
from smlm_drift.estimators.quality.split_half import lateral_columns, split_half_error
from smlm_drift.estimators.quality.sufficiency import check_result
from smlm_drift.quality import DriftQuality
from smlm_drift.table import LocalizationTable

__all__ = ["attach_quality", "frc_nm", "stiff_prior_warning", "z_error_estimate_nm", "FRC_PIXEL_NM"]

#: Render pixel of the FRC (nm): well below the resolution of SMLM data.
FRC_PIXEL_NM = 5.0

#: Render pixel of the FRC (nm): well below the resolution of SMLM data.
FRC_PIXEL_NM = 5.0
def stiff_prior_warning(result: DriftResult, *, step_variance_nm2: float) -> str | None:
    """A warning when the method's random-walk prior (``step_std_nm``, per bin of ``bin_frames`` frames where
    the method bins) allows much smaller drift steps than the links measure: the trace is smoother than the
    drift, and neither its std nor the split halves (which share the prior) see the error."""
    step = result.parameters.get("step_std_nm")
    if step is None or step_variance_nm2 <= 0:
        return None
    per_bin = float(np.mean(np.square(np.atleast_1d(np.asarray(step, dtype=float)))))
    prior = per_bin / max(int(result.parameters.get("bin_frames") or 1), 1)  # a random walk's variance per frame
    if not prior > 0 or step_variance_nm2 < STIFF_PRIOR_RATIO * prior:
        return None
    other = "plss-tracks" if result.method == "smss-bayes" else "smss-bayes"
    return (f"the drift steps measured from consecutive-frame links ({np.sqrt(step_variance_nm2):.2g} nm per "
            f"frame) are larger than the smoother's prior allows ({np.sqrt(prior):.2g} nm per frame): the trace is "
            "smoother than the drift and its std and estimated error are too small; pass a larger step_std_nm "
            f"or use {other}")


#: Link-measured step variance above this multiple of the prior's: the prior is too stiff.
STIFF_PRIOR_RATIO = 2.0
#: The link-measured step variance counts only above this many of its standard errors.
#: Median of a chi-square variable with one degree of freedom (the median of y^2 for y ~ N(0, 1)).
_MEDIAN_CHI2_1 = 0.454936


#: An FRC resolution after the correction coarser than before by more than this fraction is warned about;
#: smaller differences are within the scatter of the FRC itself (a correct estimate adds a few nm of its own).
FRC_WORSE_FRACTION = 0.05


def frc_worse_warning(before_nm: float | None, after_nm: float | None) -> str | None:
    """The warning when the correction made the FRC resolution coarser by more than ``FRC_WORSE_FRACTION``
    (both measured); None otherwise."""
    if before_nm is None or after_nm is None or not (math.isfinite(before_nm) and math.isfinite(after_nm)):
        return None
    if after_nm <= before_nm * (1.0 + FRC_WORSE_FRACTION):
        return None
    return (f"the correction made the FRC resolution worse ({before_nm:.3g} nm before, {after_nm:.3g} nm after): "
            "the drift estimate is probably not reliable; try another method or check its options before "
            "correcting with it")


def frc_nm(locs: LocalizationTable, checkpoint: Callable[[int, int], None] | None = None) -> float | None:
    """The FRC resolution (nm) of `locs` as the report measures it (None where it cannot be measured)."""
    from smlm_drift.metrics import frc_curve

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return frc_curve(locs, pixel_nm=FRC_PIXEL_NM, rng=0, checkpoint=checkpoint).resolution_nm
    except ValueError:
        return None


def z_error_estimate_nm(result: DriftResult, split_estimate_nm: float | None) -> float | None:
    """The z error estimate: the split halves' (`split_estimate_nm`), and at least the RMS of the z std where
    the z smoother followed a focus jitter (``parameters["z_prior"]`` a random walk plus a smooth drift,
    :func:`~smlm_drift.estimators.smss.bin_smoothing.smooth_bins`).  Both halves see the same jitter, so the part
    of it the smoother cannot follow is an error they share and their difference misses; that model's own
    posterior std counts it (the prior's random walk between the bins).  Measured on both 3D presets with a
    jitter of 0.3 nm per frame: split halves 0.41-0.61 nm against a true z error of 0.86-1.07 nm (ratio
    0.39-0.70), the z std's RMS 0.63-0.95 nm (rms(error / std) 1.11-1.38)."""
    from smlm_drift.estimators.smss.bin_smoothing import PRIOR_NAMES

    if split_estimate_nm is None or result.std_nm is None or "z" not in result.axes \
            or result.parameters.get("z_prior") != PRIOR_NAMES[3]:
        return split_estimate_nm
    z_std = result.std_nm[:, result.axes.index("z")]
    return max(float(split_estimate_nm), float(np.sqrt(np.mean(z_std**2))))


def _calibrated_std(result: DriftResult, std: np.ndarray, split, rmse: float, rmse_z: float | None
                    ) -> tuple[np.ndarray, float | None, float | None]:
    """The std multiplied by the halves' calibration factors (lateral axes together, z on its own), never
    beyond an RMS std equal to that axis group's error estimate (halves that degrade faster than the data
    would otherwise inflate a sound std).  Returns the std and the two factors.

    The lateral std is never shrunk.  The z std is also shrunk to its error estimate where its RMS exceeds
    it: the z smoother's smooth prior (an integrated random walk, step variance fitted by Whittle's
    likelihood) puts more curvature into the posterior than the focus drift has, so its std over-states
    the z error (rms(error / std) 0.63-0.67 for smss-bayes on both 3D presets, against z split-half ratios of
    1.14-1.28; ``benchmarks/results/quality_presets.md``).  Under the focus-jitter prior the z error
    estimate is at least the z std's RMS (:func:`z_error_estimate_nm`), so nothing shrinks there.  The
    lateral std is left alone because its halves under-read its error on filaments (split-half ratio 0.75
    on the thesis preset), where shrinking to them would make a calibrated std (1.06) over-confident."""
    std = np.array(std, dtype=float)
    lateral = lateral_columns(result.axes)
    out = []
    groups = [(lateral, split.std_factor, rmse, False)]
    if "z" in result.axes and len(result.axes) > 1:
        groups.append(([result.axes.index("z")], split.z_std_factor, rmse_z, True))
    for columns, measured, error, shrink in groups:
        if measured is None or error is None:
            out.append(None)
            continue
        raw = float(np.sqrt(np.mean(std[:, columns] ** 2)))
        ceiling = error / raw if raw > 0 else np.inf
        factor = min(max(1.0, measured), ceiling) if shrink else max(1.0, min(measured, ceiling))
        std[:, columns] *= factor
        out.append(factor)
    return std, out[0], (out[1] if len(out) > 1 else None)


def attach_quality(
    locs: LocalizationTable,
    result: DriftResult,
    *,
    method: str,
    auto_reason: str | None,
    estimate_half: Callable[[LocalizationTable], DriftResult] | None,
    notes: list[str],
    progress: Progress = None,
    frc_before: dict[str, float | None] | None = None,
) -> DriftResult:
    """`result` with its :class:`DriftQuality` (and, with a split half, its calibrated std).

    Parameters
    ----------
    locs : LocalizationTable
        The data of the estimate.
    result : DriftResult
        The estimate.
    method, auto_reason : str
        What ran, and why (``auto``).
    estimate_half : callable or None
        The same estimate for a half of the data; None: no split-half error, no FRC (the cheap report).
    notes : list of str
        Warnings already raised (data checks, the method's own); the result checks are added and warned.
    progress : callable(done, total, phase), optional
        Called before each FRC render (raise from it to cancel); the halves report through `estimate_half`.
    frc_before : dict, optional
        The FRC of `locs` before the correction, shared by several estimates of the same data (``auto``'s
        candidates): read from its key ``"nm"`` when there, else measured and stored there (it depends on
        the data only; on the bundled beads each FRC takes ~1.6 s of a 12 s run).
    """
    n_frames = int(result.n_frames)
    lower_bound = False
    rmse = rmse_z = None
    factor = factor_z = None
    std = result.std_nm
    frc = {"before": None, "after": None}
    notes = list(notes)
    if estimate_half is not None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                split = split_half_error(locs, result, estimate=estimate_half)
        except ValueError as exc:
            notes.append(f"no split-half error estimate: {exc}")
        else:
            q = link_step_variance_nm2(locs)
            walk = (walk_step_variance_nm2(locs, step_variance_nm2=q)
                    if result.method in (*SEGMENT_METHODS, "plss-tracks") else None)  # the others: not used
            unresolved = unresolved_drift_nm(locs, result, step_variance_nm2=q, walk_variance_nm2=walk)
            # smss-bayes's walk within its bins: shared by the halves, in its std already (not added there)
            within = float(result.parameters.get("within_bin_rms_nm") or 0.0) if result.method == "smss-bayes" \
                else 0.0
            rmse = float(np.sqrt(split.rmse_estimate_nm ** 2 + unresolved ** 2 + within ** 2))
            stiff = stiff_prior_warning(result, step_variance_nm2=q)
            lower_bound = stiff is not None
            if stiff is not None:
                warnings.warn(f"{method}: {stiff}", DataSufficiencyWarning, stacklevel=4)
                notes.append(stiff)
            rmse_z = z_error_estimate_nm(result, split.z_rmse_estimate_nm)
            if std is not None:
                std, factor, factor_z = _calibrated_std(result, std, split, rmse, rmse_z)
                if unresolved > 0:  # the shared error the model does not know of (lateral)
                    lateral = lateral_columns(result.axes)
                    std = std.copy()
                    std[:, lateral] = np.sqrt(std[:, lateral] ** 2 + unresolved**2)
        from smlm_drift.metrics import FRC_STEPS

        def frc_checkpoint(offset: int, phase: str) -> Callable[[int, int], None]:
            # the two FRCs as one progress of 2 FRC_STEPS, a checkpoint after each render, transform, ring sum
            return lambda done, total: report(progress, offset + done, 2 * total, phase)

        report(progress, 0, 2 * FRC_STEPS, "error estimate: FRC before")
        if frc_before is not None and "nm" in frc_before:
            before = frc_before["nm"]
        else:
            before = frc_nm(locs, checkpoint=frc_checkpoint(0, "error estimate: FRC before"))
            if frc_before is not None:
                frc_before["nm"] = before
        report(progress, FRC_STEPS, 2 * FRC_STEPS, "error estimate: FRC after")
        after = frc_nm(apply_drift(locs, result, extrapolate="hold"),
                        checkpoint=frc_checkpoint(FRC_STEPS, "error estimate: FRC after"))
        frc = {"before": before, "after": after}
        worse = frc_worse_warning(before, after)
        if worse is not None:  # napari's dock said so; the command line's --report did not (QA)
            warnings.warn(f"{method}: {worse}", DataSufficiencyWarning, stacklevel=4)
            notes.append(worse)
        report(progress, 2 * FRC_STEPS, 2 * FRC_STEPS, "error estimate: FRC after")
    mean_std = None if std is None else float(np.sqrt(np.mean(std**2)))
    found = check_result(locs, result, error_nm=rmse if rmse is not None else mean_std)
    for text in found:
        warnings.warn(f"{method}: {text}", DataSufficiencyWarning, stacklevel=4)
    notes.extend(found)
    quality = DriftQuality(
        method=method, auto_reason=auto_reason, seconds=float(result.seconds), n_localizations=len(locs),
        n_frames=n_frames, localizations_per_frame=len(locs) / max(n_frames, 1), rmse_estimate_nm=rmse,
        mean_std_nm=mean_std, std_calibration_factor=factor, frc_resolution_nm=frc,
        rmse_estimate_z_nm=rmse_z, std_calibration_factor_z=factor_z, rmse_estimate_is_lower_bound=lower_bound,
        warnings=tuple(dict.fromkeys(" ".join(n.split()) for n in notes)),
    )
    return result.replace(std_nm=std, quality=quality)
