"""One drift correction of a data set, as the widgets run it in a worker thread: estimate (or read) the drift,
apply it, check it, and prepare every layer, so the GUI thread only hands finished data to napari.

No Qt and no napari import: callable (and tested) without a viewer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from smlm_drift._napari.checks import sufficiency_warnings
from smlm_drift._napari.layers import LayerDataTuple, table_layer_data
from smlm_drift._napari.methods import auto_choice
from smlm_drift._napari.results import DRIFT_KEY, TRUTH_KEY, links_layer_data, unmeasured_axes
from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.table import LocalizationTable

__all__ = ["Correction", "FRC_MAX_PIXELS", "FrcResolution", "correct_dataset", "correction_from_drift",
           "frc_resolution",
           "can_estimate_z", "corrected_name"]

#: Largest side (px) of the FRC renders: at most ~2 s on two cores for a 10 µm field at 5 nm; larger fields
#: use a coarser pixel (measured with benchmarks; 4,096 px took 7.5 s on the bead sample's 30 µm field).
FRC_MAX_PIXELS = 2048
#: Render pixel of the FRC (nm), as :func:`smlm_drift.metrics.frc_curve`'s default.
FRC_PIXEL_NM = 5.0
#: Fewer localizations give FRC curves of chance coincidences (the halves of a few hundred blinking molecules
#: correlate at every frequency): not computed.
MIN_FRC_LOCALIZATIONS = 1000


@dataclass(frozen=True, eq=False)
class Correction:
    """A finished correction of the data set `name`, ready for the viewer.

    Attributes
    ----------
    name : str
        The data set (outputs are ``"<name> corrected"``, ``"<name> links"``).
    locs, corrected : LocalizationTable
        The table before and after.
    result : DriftResult
        The drift that was subtracted.
    layers : tuple of layer-data tuples
        Corrected render and Points, links of linking methods (each carrying the drift and the truth).
    warnings : tuple of str
        What the widget's own checks found (:func:`~smlm_drift._napari.checks.sufficiency_warnings`).
    notes : tuple of str
        Information for the status line (why auto chose a method, z not corrected, ...).
    truth : DriftResult, optional
        The true drift of a simulation.
    method : str
        The method that estimated the drift, ``"file"`` for a drift read from a file.
    source : str
        The name of that file (``""`` when the drift was estimated).
    """

    name: str
    locs: LocalizationTable
    corrected: LocalizationTable
    result: DriftResult
    layers: tuple[LayerDataTuple, ...]
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    truth: DriftResult | None = None
    method: str = ""
    source: str = ""

    @property
    def layer_names(self) -> tuple[str, ...]:
        return tuple(kwargs["name"] for _, kwargs, _ in self.layers)


def corrected_name(name: str) -> str:
    return f"{name} corrected"


def can_estimate_z(method: str) -> bool:
    """Whether `method` has an ``estimate_z`` option (every estimator has one: z when the table has z)."""
    from smlm_drift.estimators import method_options

    return any(o.name == "estimate_z" for o in method_options(method))


def _layers(locs: LocalizationTable, corrected: LocalizationTable, result: DriftResult, *, name: str,
            truth: DriftResult | None) -> tuple[LayerDataTuple, ...]:
    meta: dict[str, Any] = {DRIFT_KEY: result}
    if truth is not None:
        meta[TRUTH_KEY] = truth
    layers = list(table_layer_data(corrected, name=corrected_name(name), metadata=meta))
    links = getattr(result.diagnostics, "links", None)
    if links is not None:
        vectors = links_layer_data(locs, links, kept=getattr(result.diagnostics, "links_kept", None),
                                   name=f"{name} links")
        vectors[1]["metadata"] = dict(meta)
        layers.append(vectors)
    return tuple(layers)


def correct_dataset(
    locs: LocalizationTable,
    *,
    name: str,
    method: str,
    options: dict[str, Any],
    correct_z: bool = True,
    truth: DriftResult | None = None,
    progress: Progress = None,
    quality: bool = False,
) -> Correction:
    """Estimate the drift of `locs` with `method` (``"auto"`` resolved here, with the reason), subtract it and
    build the layers.  `correct_z` (3D tables) asks the method to estimate z where it can; `quality` adds
    the split-half error estimate to ``result.quality`` (about twice the time).

    Raises what the estimator raises (``ValueError`` for bad options); a raising `progress` cancels.
    """
    from smlm_drift.estimators import estimate_drift

    notes: list[str] = []
    chosen = method
    if method == "auto":
        chosen, why = auto_choice(locs)
        notes.append(why)
    options = dict(options)
    if locs.has_z and can_estimate_z(chosen):
        options["estimate_z"] = bool(correct_z)
    elif locs.has_z and correct_z:
        notes.append(f"{chosen} estimates x and y only: z is left as it is")
    result = estimate_drift(locs, method=chosen, progress=progress, quality=quality, **options)
    if method == "auto":
        import dataclasses

        reason = dataclasses.replace(result.quality, auto_reason=why) if result.quality is not None else None
        result = result.replace(parameters={**result.parameters, "auto": chosen}, quality=reason)
    from smlm_drift.estimators.common.jumps import stage_bumps_text

    bumps = stage_bumps_text(result.parameters, frame_origin=result.frame_origin)
    if bumps is not None:
        notes.append(bumps)
    return _finish(locs, result, name=name, truth=truth, notes=notes, method=chosen, progress=progress)


def correction_from_drift(locs: LocalizationTable, drift: DriftResult, *, name: str,
                          truth: DriftResult | None = None, progress: Progress = None, source: str = "") -> Correction:
    """Subtract a drift read from a file (estimated on another channel; `source`: its name, for the status):
    the frames it does not cover take the drift of its nearest end, which is said in a warning."""
    warnings = []
    first, last = int(drift.frames[0]), int(drift.frames[-1])
    outside = int(np.count_nonzero((locs.frame < first) | (locs.frame > last)))
    if outside:
        origin = locs.frame_origin
        warnings.append(f"the drift file covers frames {first + origin}..{last + origin} but {outside:,} "
                        f"localizations lie outside them; they were corrected with the drift of the nearest end")
    if locs.has_z and "z" not in drift.axes:
        warnings.append("the drift file has no z column: z is left as it is")
    out = _finish(locs, drift, name=name, truth=truth, notes=[], method="file", progress=progress, check=False,
                  extrapolate="hold" if outside else None)
    return replace(out, warnings=tuple(warnings) + out.warnings, source=source)


def _finish(locs: LocalizationTable, result: DriftResult, *, name: str, truth: DriftResult | None,
            notes: list[str], method: str, progress: Progress, check: bool = True,
            extrapolate: str | None = None) -> Correction:
    report(progress, 0, 1, "correcting and rendering")
    corrected = apply_drift(locs, result, extrapolate=extrapolate)
    layers = _layers(locs, corrected, result, name=name, truth=truth)
    report(progress, 1, 1, "correcting and rendering")
    warnings = tuple(sufficiency_warnings(locs, result)) if check else ()
    if not check and unmeasured_axes(result):
        warnings += (f"the drift along {', '.join(unmeasured_axes(result))} is zero at every frame",)
    return Correction(name=name, locs=locs, corrected=corrected, result=result, layers=layers, warnings=warnings,
                      notes=tuple(notes), truth=truth, method=method)


@dataclass(frozen=True)
class FrcResolution:
    """FRC resolution of a table.

    Attributes
    ----------
    nm : float
        Resolution (nm); NaN when the curve never falls below the threshold: the two halves agree at every
        frequency the renders resolve (sharp, or repeated structure such as beads).
    finest_nm : float
        The finest resolution the renders can show (1 / their highest frequency, two pixels).
    """

    nm: float
    finest_nm: float

    @property
    def text(self) -> str:
        """``"41.3 nm"``, ``"not measurable"`` (:attr:`why` says why) or ``"not computed (…)"``."""
        if math.isfinite(self.nm):
            return f"{self.nm:.1f} nm"
        if not math.isfinite(self.finest_nm):
            return f"not computed (fewer than {MIN_FRC_LOCALIZATIONS:,} localizations)"
        return "not measurable"

    @property
    def why(self) -> str:
        """Why the resolution is not measurable, in plain words (``""`` when it is, or was not computed)."""
        if math.isfinite(self.nm) or not math.isfinite(self.finest_nm):
            return ""
        return (f"the FRC curve never drops below 1/7 down to {self.finest_nm:.0f} nm (too few or too sparse "
                "localizations, such as beads or fiducials, or finer than the FRC renders resolve)")


def frc_resolution(locs: LocalizationTable, *, progress: Progress = None,
                   phase: str = "FRC resolution") -> FrcResolution:
    """FRC resolution of a table (:func:`smlm_drift.metrics.frc_curve`) with a fixed split, so before and after
    compare like with like."""
    from smlm_drift.metrics import frc_curve

    report(progress, 0, 1, phase)
    if len(locs) < MIN_FRC_LOCALIZATIONS:
        return FrcResolution(nm=math.nan, finest_nm=math.nan)
    curve = frc_curve(locs, pixel_nm=FRC_PIXEL_NM, rng=0, max_pixels=FRC_MAX_PIXELS)
    report(progress, 1, 1, phase)
    finest = 1.0 / float(curve.frequency_per_nm[-1]) if len(curve.frequency_per_nm) > 1 else math.nan
    return FrcResolution(nm=float(curve.resolution_nm), finest_nm=finest)
