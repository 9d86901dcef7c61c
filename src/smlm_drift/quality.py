"""The quality report of a drift estimate: what ran, on how much data, and how far to trust it.

:class:`DriftQuality` is what :func:`~smlm_drift.estimators.estimate_drift` attaches to its result as
``result.quality`` (the cheap checks always; the split-half error and the FRC with ``quality=True``), what
``smlm-drift estimate/correct --report REPORT.json`` writes and what the widget shows.  How its numbers
are computed: :mod:`smlm_drift.estimators.quality` and docs/algorithms.md, "Quality report".
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["DriftQuality"]


@dataclass(frozen=True)
class DriftQuality:
    """How far to trust a drift estimate, from the data alone (no ground truth).

    Attributes
    ----------
    method : str
        The estimator that ran (for ``auto``, the one it chose).
    auto_reason : str or None
        What decided ``auto``'s choice (None when a method was named).
    seconds : float
        Wall-clock time of the estimate (s), without the quality report's own work.
    total_seconds : float or None
        Wall-clock time of the whole call (s): the estimate, the quality report's halves and FRC, and for
        ``auto`` by evidence every candidate it ran; None when not measured.
    n_localizations, n_frames : int
        Size of the data: localizations, and frames from the first to the last.
    localizations_per_frame : float
        Their ratio.
    rmse_estimate_nm : float or None
        Truth-free estimate of the drift's RMSE (nm per lateral axis, mean offset removed) from two halves
        of the blinking events; None when not computed (``quality=False``) or not defined.
    mean_std_nm : float or None
        RMS of the reported per-frame std over frames and axes (nm), after its calibration; None when the
        method gives no std.
    std_calibration_factor : float or None
        Factor the method's own lateral std was multiplied by (>= 1), measured on the split halves.
    frc_resolution_nm : dict
        ``{"before": ..., "after": ...}``: Fourier ring correlation resolution (nm) of the data as read and
        after this correction; None where not computed or not reached.
    warnings : tuple of str
        Everything that limits trust in the estimate, each with its numbers and the fix.
    rmse_estimate_z_nm, std_calibration_factor_z : float or None
        The same for z, on its own (3D tables only).
    rmse_estimate_is_lower_bound : bool
        The method's random-walk prior allows smaller drift steps than the consecutive-frame links measure:
        its trace is smoother than the drift and the split halves, which share the prior, see only part of
        the error, so ``rmse_estimate_nm`` and the std are lower bounds (a warning says so, with the fix).
    """

    method: str
    auto_reason: str | None = None
    seconds: float = 0.0
    n_localizations: int = 0
    n_frames: int = 0
    localizations_per_frame: float = 0.0
    rmse_estimate_nm: float | None = None
    mean_std_nm: float | None = None
    std_calibration_factor: float | None = None
    frc_resolution_nm: dict[str, float | None] = field(default_factory=lambda: {"before": None, "after": None})
    warnings: tuple[str, ...] = ()
    rmse_estimate_z_nm: float | None = None
    std_calibration_factor_z: float | None = None
    rmse_estimate_is_lower_bound: bool = False
    total_seconds: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))
        for name in ("rmse_estimate_nm", "mean_std_nm", "std_calibration_factor", "rmse_estimate_z_nm",
                     "std_calibration_factor_z", "total_seconds"):
            object.__setattr__(self, name, _finite(getattr(self, name)))
        object.__setattr__(self, "frc_resolution_nm", {"before": _finite(self.frc_resolution_nm.get("before")),
                                                       "after": _finite(self.frc_resolution_nm.get("after"))})

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values (NaN becomes None); ``warnings`` as a list."""
        out = asdict(self)
        out["warnings"] = list(self.warnings)
        for key in ("rmse_estimate_nm", "mean_std_nm", "std_calibration_factor", "seconds",
                    "localizations_per_frame", "rmse_estimate_z_nm", "std_calibration_factor_z"):
            out[key] = _finite(out[key])
        return out

    def to_json(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dict` as JSON (atomically)."""
        from smlm_drift.io._atomic import atomic_path

        with atomic_path(os.fspath(path)) as tmp, open(tmp, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=1)
            fh.write("\n")

    def trust_text(self) -> str:
        """``"estimated error 1.2 nm, std 1.1 nm"``: what was computed of the two (``">= 1.2 nm"`` where the
        estimate is only a lower bound; ``"1.2 nm (z 0.4 nm)"`` where z has its own), ``"no error estimate"``
        where neither was."""
        at_least = ">= " if self.rmse_estimate_is_lower_bound and self.rmse_estimate_nm is not None else ""
        parts = [f"{name} {at_least}{_nm(value)}" for name, value in
                 (("estimated error", self.rmse_estimate_nm), ("std", self.mean_std_nm)) if value is not None]
        if self.rmse_estimate_nm is not None and self.rmse_estimate_z_nm is not None:
            parts[0] += f" (z {_nm(self.rmse_estimate_z_nm)})"  # the lateral one does not cover z
        return ", ".join(parts) or NO_ERROR_ESTIMATE

    def summary_lines(self) -> tuple[str, str]:
        """Two lines for a terminal or a status bar: what ran on what, and how far to trust it."""
        chosen = f"{self.method} (auto: {self.auto_reason})" if self.auto_reason else self.method
        first = (f"{chosen}: {self.n_localizations:,} localizations, {self.n_frames:,} frames "
                 f"({self.localizations_per_frame:.3g} per frame), {self.seconds:.2f} s")
        if self.total_seconds is not None and self.total_seconds > self.seconds + TOTAL_SHOWN_ABOVE_S:
            first += f" ({self.total_seconds:.1f} s in all)"
        parts = [self.trust_text()]
        before, after = self.frc_resolution_nm["before"], self.frc_resolution_nm["after"]
        if before is not None or after is not None:
            parts.append(f"FRC {_nm(before)} -> {_nm(after)}")
        parts.append(f"{len(self.warnings)} warning{'s' if len(self.warnings) != 1 else ''}"
                     + (f": {self.warnings[0]}" if self.warnings else ""))
        return first, "; ".join(parts)


#: What :meth:`DriftQuality.trust_text` says when neither an error estimate nor a std was computed.
NO_ERROR_ESTIMATE = "no error estimate"
#: The summary gives the whole call's time too (the error estimate's halves and FRC, auto's candidates, the
#: data check) when it exceeds the estimate's by more than this (s).
TOTAL_SHOWN_ABOVE_S = 0.5


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _nm(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g} nm"
