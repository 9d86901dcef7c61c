"""The registry of estimators behind ``estimate_drift(locs, method=...)``."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
import time
import typing
import warnings
from collections.abc import Callable, Iterator, MutableMapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.errors import DataSufficiencyWarning
from smlm_drift.estimators.common.contract import option_renames
from smlm_drift.estimators.common.option import describe_hint, numpydoc_parameters
from smlm_drift.estimators.common.progress import Progress, prefixed, report
from smlm_drift.estimators.quality import attach_quality, check_data
from smlm_drift.table import LocalizationTable

__all__ = ["METHODS", "MethodName", "estimate_drift", "method_options", "OptionSpec", "LINKING_METHODS"]

#: name -> (module, function) of each estimator, in the order the method lists show them.
_ESTIMATORS = {
    "dcc": ("smlm_drift.estimators.xcorr", "estimate_drift_dcc"),
    "mcc": ("smlm_drift.estimators.xcorr", "estimate_drift_mcc"),
    "rcc": ("smlm_drift.estimators.xcorr", "estimate_drift_rcc"),
    "plss": ("smlm_drift.estimators.plss", "estimate_drift_plss"),
    "plss-tracks": ("smlm_drift.estimators.plss", "estimate_drift_plss_tracks"),
    "smss1d": ("smlm_drift.estimators.smss", "estimate_drift_smss1d"),
    "smss2d": ("smlm_drift.estimators.smss", "estimate_drift_smss2d"),
    "smss-bayes": ("smlm_drift.estimators.smss", "estimate_drift_smss_bayes"),
}


class _Estimators(MutableMapping):
    """name -> estimator function, each family imported on first use: a command line that runs ``rcc`` does
    not load the state-space methods (and numba with them)."""

    def __init__(self) -> None:
        self._loaded: dict[str, Callable[..., DriftResult]] = {}
        self._names = list(_ESTIMATORS)

    def __getitem__(self, name: str) -> Callable[..., DriftResult]:
        if name not in self._loaded:
            if name not in _ESTIMATORS:
                raise KeyError(name)
            module, function = _ESTIMATORS[name]
            self._loaded[name] = getattr(importlib.import_module(module), function)
        return self._loaded[name]

    def __setitem__(self, name: str, func: Callable[..., DriftResult]) -> None:  # tests replace an estimator
        if name not in self._names:
            self._names.append(name)
        self._loaded[name] = func

    def __delitem__(self, name: str) -> None:
        self._names.remove(name)
        self._loaded.pop(name, None)

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._names))

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def __repr__(self) -> str:
        return f"METHODS({', '.join(self._names)})"


#: name -> estimator function ``f(locs, *, options..., progress=None) -> DriftResult`` (imported on first use).
METHODS: MutableMapping[str, Callable[..., DriftResult]] = _Estimators()

MethodName = Literal["auto", "dcc", "mcc", "rcc", "plss", "plss-tracks", "smss1d", "smss2d", "smss-bayes"]

#: Methods whose diagnostics carry links (row-index pairs) the viewer can draw.
LINKING_METHODS = ("plss",)


@dataclass(frozen=True)
class OptionSpec:
    """One option of an estimator, for command lines and widgets: everything comes from the estimator's
    signature, its type hints (:class:`~smlm_drift.estimators.common.option.Option` metadata) and its
    numpydoc.

    Attributes
    ----------
    name : str
        Keyword of the estimator.
    default : Any
        Its default (None: derived from the data).
    annotation : str
        The type hint as text, e.g. ``"int | None"``.
    kind : {"int", "float", "bool", "choice", "other"}
        How the value is entered ("other": arrays or results, only from Python).
    choices : tuple
        Allowed words (a ``Literal``), alone or next to a number (``"auto"``).
    optional : bool
        None is allowed: the value is derived from the data.
    label, unit : str
        The option in words and its unit (``"nm"``, ``"frames"``, ...; ``""`` for none).
    minimum, maximum, step : float or None
        Limits the estimator accepts, and a spin-box increment.
    description : str
        The numpydoc description of the option.
    """

    name: str
    default: Any
    annotation: str
    kind: str = "other"
    choices: tuple = ()
    optional: bool = False
    label: str = ""
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    step: float | None = None
    description: str = ""


def _check_method(method: str) -> str:
    if method == "auto" or method in METHODS:
        return method
    raise ValueError(f"method must be 'auto' or one of {sorted(METHODS)}, got {method!r}")


def method_options(method: str) -> list[OptionSpec]:
    """Options of an estimator (everything but the table and ``progress``), in signature order."""
    func = METHODS[_check_method(method)]
    hints = typing.get_type_hints(func, include_extras=True)
    docs = numpydoc_parameters(func.__doc__)
    out = []
    for name, p in inspect.signature(func).parameters.items():
        if p.kind is not inspect.Parameter.KEYWORD_ONLY or name == "progress":
            continue
        t = describe_hint(hints[name])
        o = t.option
        out.append(OptionSpec(name=name, default=p.default, annotation=_plain_annotation(p.annotation), kind=t.kind,
                              choices=t.choices, optional=t.optional,
                              label=o.label if o else name.replace("_", " ").capitalize(), unit=o.unit if o else "",
                              minimum=o.minimum if o else None, maximum=o.maximum if o else None,
                              step=o.step if o else None, description=docs.get(name, "")))
    return out


def _plain_annotation(annotation: Any) -> str:
    """The type of an annotation as text, without its ``Annotated`` metadata."""
    text = str(annotation)
    match = re.fullmatch(r"Annotated\[(.*), Option\(.*\)\]", text, flags=re.S)
    return match.group(1) if match else text


def renamed_options_of(method: str) -> dict[str, str]:
    """Old option name -> new name, for the options `method` renamed (accepted for one release)."""
    return option_renames(METHODS[_check_method(method)])


def estimate_drift(
    locs: LocalizationTable,
    *,
    method: MethodName = "auto",
    progress: Progress = None,
    quality: bool = False,
    **options: Any,
) -> DriftResult:
    """Estimate the drift of `locs` with the named method.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    method : str
        ``"auto"`` (the best method for this data, see :func:`~smlm_drift.estimators.auto.resolve_auto`)
        or one of ``METHODS``.
    progress : callable(done, total[, phase]), optional
        Progress callback; raise from it to cancel.
    quality : bool
        Also estimate the error without ground truth (the method runs again on two halves of the
        blinking events: about twice the time), calibrate the std with it and measure the FRC resolution
        before and after; see :class:`~smlm_drift.quality.DriftQuality`.  Without it the result's
        ``quality`` holds the facts of the run and the warnings only.  With ``method="auto"`` (and no
        options) on data where several methods contend
        (:func:`~smlm_drift.estimators.auto.auto_candidates`), each runs and, where both have a split-half
        error, the result is their combination weighed by their inverse squared errors (method
        ``"smss-bayes + plss-tracks"``, :mod:`~smlm_drift.estimators.ensemble`; more accurate than either on
        every configuration of the robustness sweep), else the one with the smaller error is kept;
        ``quality.auto_reason`` gives the numbers.
    **options
        Options of the chosen method (see its function, e.g.
        :func:`~smlm_drift.estimators.xcorr.estimate_drift_rcc`).

    Returns
    -------
    DriftResult
        Drift of every frame from the first to the last, ``d(first) = 0``; with ``method="auto"`` its
        ``parameters["auto"]`` names the method that ran; ``quality`` says how far to trust it.  On a
        table with z every method estimates z too unless ``estimate_z=False`` is passed.

    Raises
    ------
    InsufficientDataError
        Data on which any drift would be noise (no structure seen twice); the message gives the numbers.
    ValueError
        An unknown method, an option the method does not have (the message lists its options), a result
        without z for a table with z (never dropped silently), or what the method itself raises.

    Warns
    -----
    DataSufficiencyWarning
        Data that support the estimate weakly, a trace not larger than its own error, a drift beyond what
        the field allows; every warning raised during the estimate is also in ``quality.warnings``.

    Notes
    -----
    Run in the main thread, or in another one on at most 2 M localizations (napari's workers), large
    temporaries reuse the memory freed by earlier ones instead of fresh pages, and the freed memory goes back
    to the system at the end (glibc Linux; ``SMLM_DRIFT_REUSE_HEAP=0`` switches it off; :mod:`smlm_drift._heap`).
    """
    from smlm_drift._heap import reused_heap  # the allocator's setting for the run (glibc Linux)

    with reused_heap(localizations=len(locs)):
        began = time.perf_counter()
        name = _check_method(method)
        if name == "auto":  # auto's data measures link frames (compiled code): loaded when auto runs
            from smlm_drift.estimators.auto import auto_candidates, explain_auto, pick_by_split_half
            from smlm_drift.estimators.ensemble import combine_auto_candidates
        if name == "auto" and quality and not options:
            candidates = auto_candidates(locs)
            if len(candidates) > 1:
                results, raised, frc_before = {}, {}, {}
                for c in candidates:  # only the chosen one's warnings are passed on (the reason names the others')
                    with warnings.catch_warnings(record=True) as raised[c]:
                        warnings.simplefilter("always")
                        results[c] = _estimate_one(locs, c, options={}, progress=progress, quality=True, reason=None,
                                                   frc_before=frc_before)
                name, reason = pick_by_split_half(
                    {c: r.quality.rmse_estimate_nm for c, r in results.items()},
                    lower_bounds=[c for c, r in results.items() if r.quality.rmse_estimate_is_lower_bound],
                    no_drift=[c for c, r in results.items() if _no_drift(r)])
                combined = combine_auto_candidates(locs, results, began=began) \
                    if COMBINE_CANDIDATES and not any(_no_drift(r) for r in results.values()) else None
                seen = set()  # a combination passes on both candidates' warnings, each once
                for w in (w for c in (candidates if combined is not None else (name,)) for w in raised[c]):
                    if str(w.message) not in seen:
                        seen.add(str(w.message))
                        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
                if combined is not None:
                    return combined
                best = results[name]
                return best.replace(parameters={**best.parameters, "auto": name},
                                    quality=dataclasses.replace(best.quality, auto_reason=reason,
                                                                total_seconds=time.perf_counter() - began))
        reason = None
        if name == "auto":
            name, reason = explain_auto(locs)
        result = _estimate_one(locs, name, options=options, progress=progress, quality=quality, reason=reason)
        if method == "auto":
            result = result.replace(parameters={**result.parameters, "auto": name})
        return result.replace(quality=dataclasses.replace(result.quality, total_seconds=time.perf_counter() - began))


#: ``auto`` with ``quality=True`` returns the combination of its two candidates where both have a split-half
#: error (:mod:`~smlm_drift.estimators.ensemble`); False returns the one with the smaller error.
COMBINE_CANDIDATES = True


def _no_drift(result: DriftResult) -> bool:
    """Whether `result`'s lateral trace is all zeros: no drift measured (a method's fallback), not an estimate."""
    from smlm_drift.estimators.quality.split_half import lateral_columns

    return bool(np.all(result.drift_nm[:, lateral_columns(result.axes)] == 0))


def _estimate_one(locs: LocalizationTable, name: str, *, options: dict[str, Any], progress: Progress,
                  quality: bool, reason: str | None, frc_before: dict | None = None) -> DriftResult:
    """One method, its options checked (old names accepted with a warning), with its quality report
    (`frc_before`: :func:`~smlm_drift.estimators.quality.report.attach_quality`'s, shared by auto's candidates)."""
    allowed = {o.name for o in method_options(name)}
    options = dict(options)
    for old, new in renamed_options_of(name).items():
        if old in options and new not in options:
            warnings.warn(f"option {old} of {name} is deprecated and will be removed; use {new}", DeprecationWarning,
                          stacklevel=3)
            options[new] = options.pop(old)
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for method {name!r}; its options are {sorted(allowed)}")
    result, notes = _run_checked(locs, name, progress=progress, options=options)
    if locs.has_z and options.get("estimate_z", None) is not False and "z" not in result.axes:
        # never drop z silently: every registered method estimates it (this guards future ones)
        raise ValueError(f"method {name!r} returned no z drift for a table with z; pass estimate_z=False to "
                         "estimate x and y only, or choose a method that estimates z (e.g. 'auto' or 'rcc')")

    halves_done = [0]
    half_options = halves_options(name, options, result)

    def estimate_half(half: LocalizationTable) -> DriftResult:
        # the halves report progress (and so can be cancelled) like the full run
        halves_done[0] += 1
        inner = prefixed(progress, f"error estimate, half {halves_done[0]} of 2")
        return METHODS[name](half, progress=inner, **half_options)

    return attach_quality(locs, result, method=name, auto_reason=reason,
                          estimate_half=estimate_half if quality else None, notes=notes, progress=progress,
                          frc_before=frc_before)


#: Settings a method derives from the data that the halves of its split-half error take from the full
#: data's result instead of deriving their own from half the data: the difference of the halves then measures
#: the noise of the estimate the user got, not that of a differently configured one.  smss-bayes: a half's
#: own random-walk step (EM on half the bins), window and bins made its error grow 1.7-2.5x where the std
#: grew 1.0-1.3x, and the split-half error over-estimated by up to 1.8x (docs/algorithms.md, "Split-half
#: error").
HALVES_INHERIT = {"smss-bayes": ("bin_frames", "grid_pixel_nm", "smooth_sigma_nm", "window_half_width_nm",
                                 "step_std_nm")}
#: plss-tracks' halves take the full data's learned prior per axis (step and order, as ``lateral_prior``)
#: when the user set none: on the bundled real beads, whose field shakes by ~5 nm from frame to frame, the
#: halves learned an x step of 0.77 nm per frame (the full data 5.46 nm), missed the shake alike (3.5 nm
#: from the beads' mean trajectory each, the full data 1.5 nm) and agreed to 0.44 nm.
HALVES_PRIOR = {"plss-tracks": ("lateral_prior", "step_std_nm", "prior_order"),
                "smss-bayes": ("lateral_prior", "smoothing_step_std_nm", "smoothing_prior_order")}
#: ... smss-bayes's halves the prior of its final smoothing (:mod:`~smlm_drift.estimators.smss.lateral_smoothing`):
#: on blinking filaments with background (robustness sweep sets 3 and 15) the halves' own fits chose a random
#: walk where the full data chose a smooth prior, and the split-half error read 2.00 / 1.85x the true error
#: (std calibration 0.52 / 0.55); with the full data's prior 1.29 / 1.12x (0.94 / 1.10).
#: A user's option that sets the same prior instead (plss-tracks: a step for both axes) keeps the halves' own.
PRIOR_CONFLICTS = {"plss-tracks": "step_std_nm"}


def halves_options(name: str, options: dict[str, Any], result: DriftResult) -> dict[str, Any]:
    """Options of the two halves of the split-half error of `result` (method `name` run with `options`):
    the same, plus the full data's stage bumps (with half the links a half may miss a bump and err by it)
    and the settings of ``HALVES_INHERIT`` the user left to the data (a per-axis step as its RMS), and
    ``HALVES_PRIOR``'s learned prior per axis."""
    half = dict(options)
    allowed = {o.name for o in method_options(name)}
    if "stage_bump_frames" in allowed and options.get("stage_bump_frames") is None:
        # with their vectors: a jump beyond the link radius is measured near the full data's vector
        half["stage_bump_frames"] = [{k: b[k] for k in ("frame", "vector_nm") if k in b}
                                     for b in result.parameters.get("stage_bumps", [])]
    for key in HALVES_INHERIT.get(name, ()):
        value = result.parameters.get(key)
        if options.get(key) is None and value is not None:
            half[key] = float(np.sqrt(np.mean(np.square(value)))) if np.ndim(value) else value
    if name not in HALVES_PRIOR:
        return half
    key, step_key, order_key = HALVES_PRIOR[name]
    step, order = result.parameters.get(step_key), result.parameters.get(order_key)
    conflict = PRIOR_CONFLICTS.get(name)
    if options.get(key) is None and (conflict is None or options.get(conflict) is None) \
            and step is not None and order is not None and len(step) == len(order) == 2:
        half[key] = [(float(s), int(o)) for s, o in zip(step, order, strict=True)]
    return half


def _run_checked(locs: LocalizationTable, name: str, *, progress: Progress,
                 options: dict[str, Any]) -> tuple[DriftResult, list[str]]:
    """Run the method and check the data (refused: :class:`~smlm_drift.errors.InsufficientDataError`); the
    warnings raised on the way are passed on and returned as text."""
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = METHODS[name](locs, progress=progress, **options)
            phase = f"{name}: checking the data"
            report(progress, 0, 1, phase)
            # after the method, which checks its options and the table first; on data this check
            # refuses the method is quick (it has next to nothing to work on)
            for text in check_data(locs, method=name,
                                   checkpoint=lambda done, total: report(progress, done, max(total, 1), phase)):
                warnings.warn(f"{name}: {text}", DataSufficiencyWarning, stacklevel=2)
            report(progress, 1, 1, phase)  # the progress ends complete
    finally:
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    return result, [str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)]
