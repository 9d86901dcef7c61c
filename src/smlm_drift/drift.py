"""The one result type of every drift estimator, and its application to a table.

Sign convention (docs/algorithms.md, "Conventions"): ``observed = true + d(k) + noise``;
correction subtracts ``d(k)``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from smlm_drift.errors import DriftCoverageError
from smlm_drift.quality import DriftQuality
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:  # pandas loads when a data frame is made
    import pandas as pd

__all__ = ["DriftResult", "Diagnostics", "apply_drift", "read_drift_csv"]

_AXES_ALL = ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class Diagnostics:
    """Base of the estimators' diagnostics: each family has a frozen dataclass of its own intermediate
    results (:class:`~smlm_drift.estimators.xcorr.XcorrDiagnostics`, ...), read as attributes.

    Reading them by key (``result.diagnostics["links"]``, ``.get``), as the untyped dict of earlier
    versions allowed, still works for this release and warns (``DeprecationWarning``).
    """

    def _names(self) -> tuple[str, ...]:
        return tuple(f.name for f in fields(self))

    def as_dict(self) -> dict[str, Any]:
        """The diagnostics that are set (not None), by name."""
        return {name: getattr(self, name) for name in self._names() if getattr(self, name) is not None}

    def __getitem__(self, key: str) -> Any:
        _warn_key_access(key)
        if key not in self._names():
            raise KeyError(f"{type(self).__name__} has no {key!r}; it has {list(self._names())}")
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        _warn_key_access(key)
        value = getattr(self, key, None) if key in self._names() else None
        return default if value is None else value

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and key in self._names() and getattr(self, key) is not None

    def keys(self) -> list[str]:
        return list(self.as_dict())


def _warn_key_access(key: str) -> None:
    warnings.warn(f"reading diagnostics by key is deprecated; use the attribute: result.diagnostics.{key}",
                  DeprecationWarning, stacklevel=3)


@dataclass(frozen=True, eq=False)
class DriftResult:
    """Drift of the sample per frame, as estimated by one method.

    Attributes
    ----------
    frames : ndarray of int, shape (n_frames,)
        Consecutive 0-based frame indices, from the first to the last frame of
        the data the drift was estimated on.
    drift_nm : ndarray of float, shape (n_frames, n_axes)
        Drift ``d(k)`` in nm, anchored so that ``d(frames[0]) = 0``.
    axes : tuple of str
        Names of the columns of `drift_nm` (``("x", "y")`` or ``("x", "y", "z")``).
    std_nm : ndarray of float, shape (n_frames, n_axes), or None
        Per-frame standard deviation of the estimate, when the method gives one.
    method : str
        Name of the estimator.
    parameters : Mapping[str, Any]
        The parameters actually used (after data-derived defaults were filled in).
    diagnostics : Diagnostics or Mapping[str, Any]
        Method-specific intermediate results (segment centres, pair shifts, ...): the frozen dataclass of
        the estimator's family; results built by hand may pass a mapping.
    seconds : float
        Wall-clock time of the estimation.
    frame_origin : int
        Numbering of the first frame in the file the data came from; used when
        the drift is written to CSV so frame numbers match the input file.
    quality : DriftQuality or None
        How far to trust the estimate (:class:`~smlm_drift.quality.DriftQuality`): set by
        :func:`~smlm_drift.estimators.estimate_drift` (the split-half error with ``quality=True``).
    """

    frames: np.ndarray
    drift_nm: np.ndarray
    axes: tuple[str, ...] = ("x", "y")
    std_nm: np.ndarray | None = None
    method: str = "unknown"
    parameters: Mapping[str, Any] = field(default_factory=dict)
    diagnostics: Diagnostics | Mapping[str, Any] = field(default_factory=Diagnostics)
    seconds: float = 0.0
    frame_origin: int = 0
    quality: DriftQuality | None = None

    def __post_init__(self) -> None:
        frames = np.asarray(self.frames, dtype=np.int64).copy()
        drift = np.asarray(self.drift_nm, dtype=float).copy()
        if drift.ndim == 1:
            drift = drift[:, None]
        axes = tuple(self.axes)
        if frames.ndim != 1 or len(frames) == 0:
            raise ValueError(f"frames must be a non-empty 1D array, got shape {frames.shape}")
        if np.any(np.diff(frames) <= 0):
            raise ValueError("frames must be strictly increasing")
        if drift.shape != (len(frames), len(axes)):
            raise ValueError(f"drift_nm must have shape ({len(frames)}, {len(axes)}) for axes {axes}, got {drift.shape}")
        if not set(axes) <= set(_AXES_ALL):
            raise ValueError(f"axes must be among {_AXES_ALL}, got {axes}")
        std = None
        if self.std_nm is not None:
            std = np.asarray(self.std_nm, dtype=float).copy()
            if std.ndim == 1:
                std = std[:, None]
            if std.shape != drift.shape:
                raise ValueError(f"std_nm must have the shape of drift_nm {drift.shape}, got {std.shape}")
            std.setflags(write=False)
        frames.setflags(write=False)
        drift.setflags(write=False)
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "drift_nm", drift)
        object.__setattr__(self, "std_nm", std)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        if not isinstance(self.diagnostics, Diagnostics):
            object.__setattr__(self, "diagnostics", MappingProxyType(dict(self.diagnostics)))

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def axis(self, name: str) -> np.ndarray:
        """Drift along one axis, shape (n_frames,)."""
        if name not in self.axes:
            raise KeyError(f"this drift has axes {self.axes}, not {name!r}")
        return self.drift_nm[:, self.axes.index(name)]

    def at(self, frames: npt.ArrayLike, *, axes: tuple[str, ...] | None = None) -> np.ndarray:
        """Drift at arbitrary (0-based) frames, shape (n, n_axes).

        Linear interpolation between the stored frames; frames outside the
        stored range take the value of the nearest end (the drift is not
        extrapolated).  Axes the result does not have (e.g. ``z`` of a 2D
        estimate) are zero.
        """
        frames = np.asarray(frames, dtype=float)
        axes = self.axes if axes is None else tuple(axes)
        out = np.zeros((frames.size, len(axes)))
        for j, name in enumerate(axes):
            if name in self.axes:
                out[:, j] = np.interp(frames.ravel(), self.frames, self.axis(name))
        return out

    def anchored(self) -> DriftResult:
        """Copy with ``d(first frame) = 0``."""
        return self.replace(drift_nm=self.drift_nm - self.drift_nm[0])

    def replace(self, **changes: Any) -> DriftResult:
        values = {f: getattr(self, f) for f in self.__dataclass_fields__}
        values.update(changes)
        return DriftResult(**values)

    # ------------------------------------------------------------------ I/O
    def to_dataframe(self, *, frame_origin: int | None = None) -> pd.DataFrame:
        """Table with ``frame`` (in the file's numbering), ``x_nm``, ``y_nm``[, ``z_nm``]
        and, when available, ``x_std_nm``, ``y_std_nm``[, ``z_std_nm``]."""
        import pandas as pd

        origin = self.frame_origin if frame_origin is None else frame_origin
        data: dict[str, np.ndarray] = {"frame": self.frames + origin}
        for j, name in enumerate(self.axes):
            data[f"{name}_nm"] = self.drift_nm[:, j]
        if self.std_nm is not None:
            for j, name in enumerate(self.axes):
                data[f"{name}_std_nm"] = self.std_nm[:, j]
        return pd.DataFrame(data)

    def to_csv(self, path: str | os.PathLike, *, frame_origin: int | None = None, overwrite: bool = False) -> None:
        """Write the drift as CSV (see :meth:`to_dataframe`), atomically.

        The first line states the frame numbering (``# smlm-drift drift; frame_origin=N``),
        so :func:`read_drift_csv` reads the file in its own numbering.  An existing
        file that is not a drift CSV is not replaced unless ``overwrite=True``.
        """
        from smlm_drift.io.drift_csv import write_drift_csv

        write_drift_csv(self, path, frame_origin=frame_origin, overwrite=overwrite)

    def __repr__(self) -> str:
        span = np.ptp(self.drift_nm, axis=0)
        spans = ", ".join(f"{a}: {s:.1f} nm" for a, s in zip(self.axes, span))
        return (
            f"DriftResult(method={self.method!r}, frames {self.frames[0]}..{self.frames[-1]}, "
            f"range {spans}, std={'yes' if self.std_nm is not None else 'no'}, {self.seconds:.3g} s)"
        )


def read_drift_csv(path: str | os.PathLike, *, frame_origin: int | None = None) -> DriftResult:
    """Read a drift CSV written by :meth:`DriftResult.to_csv` or ``smlm-drift estimate``.

    A file whose first line states ``frame_origin=N`` is read in that numbering;
    for other files `frame_origin` (default 0) is the number of their first
    frame.  See :func:`smlm_drift.io.drift_csv.read_drift_csv` for the checks.
    """
    from smlm_drift.io.drift_csv import read_drift_csv as read

    return read(path, frame_origin=frame_origin)


def apply_drift(
    locs: LocalizationTable, drift: DriftResult, *, extrapolate: Literal["hold", "linear"] | None = None
) -> LocalizationTable:
    """Return a drift-corrected copy of `locs`: ``corrected = observed - d(frame)``.

    The input table is not modified.  Between the stored frames of `drift` the
    drift is interpolated linearly.  A 2D drift leaves z unchanged, with a warning unless the drift says z
    was left out on purpose (``parameters["estimate_z"]`` False: ``estimate_z=False``, ``--estimate-z false``).

    Parameters
    ----------
    locs : LocalizationTable
        Localizations to correct.
    drift : DriftResult
        Estimated drift (0-based frames, nm).
    extrapolate : {"hold", "linear"}, optional
        Frames of `locs` beyond the frames of `drift`: refused by default;
        ``"hold"`` keeps the drift of the nearest end, ``"linear"`` continues
        the trend of the last ``EXTRAPOLATION_FIT_FRAMES`` frames at that end.
        Either way a warning gives the numbers.

    Returns
    -------
    LocalizationTable
        Same rows and columns; position columns corrected.  Its metadata records
        the correction under ``"drift_correction"``.

    Raises
    ------
    DriftCoverageError
        `drift` shares no frame with `locs`, or covers them only in part and
        `extrapolate` is not given.
    """
    if not isinstance(drift, DriftResult):
        raise TypeError(f"drift must be a DriftResult, got {type(drift).__name__}")
    if extrapolate not in (None, "hold", "linear"):
        raise ValueError(f"extrapolate must be None, 'hold' or 'linear', got {extrapolate!r}")
    outside = _check_coverage(locs, drift, extrapolate=extrapolate)
    d = drift.at(locs.frame, axes=locs.axes)
    if extrapolate == "linear" and outside.any():
        d[outside] = _linear_ends(drift, locs.frame[outside], axes=locs.axes)
    z = None if not locs.has_z else locs.z_nm - d[:, 2]
    if locs.has_z and "z" not in drift.axes and drift.parameters.get("estimate_z", True) is not False:
        # a drift file of x and y only (QA: a 3D table was "corrected" with z left drifting, without a word)
        warnings.warn(f"the drift has no z (axes {', '.join(drift.axes)}): the z of these {len(locs):,} "
                      "localizations is left as it is, not corrected; to correct z, estimate the drift from "
                      "this table (z is estimated when the table has it) or use a drift file with a z_nm column",
                      stacklevel=2)
    record = {
        "method": drift.method,
        "parameters": {k: _plain(v) for k, v in drift.parameters.items()},
        "frames": [int(drift.frames[0]), int(drift.frames[-1])],
        "axes": list(drift.axes),
        "range_nm": [float(v) for v in np.ptp(drift.drift_nm, axis=0)],
    }
    if drift.quality is not None:
        record["quality"] = drift.quality.to_dict()
    if outside.any():
        record["extrapolated"] = {"mode": extrapolate, "localizations": int(outside.sum())}
    return locs.with_positions(
        x_nm=locs.x_nm - d[:, 0], y_nm=locs.y_nm - d[:, 1], z_nm=z, metadata={"drift_correction": record}
    )


#: Frames at each end of a drift whose least-squares slope ``extrapolate="linear"`` continues.
EXTRAPOLATION_FIT_FRAMES = 100


def _check_coverage(locs: LocalizationTable, drift: DriftResult, *, extrapolate: str | None) -> np.ndarray:
    """Mask of the localizations outside the drift's frames; raise or warn as `apply_drift` documents."""
    first, last = int(drift.frames[0]), int(drift.frames[-1])
    outside = (locs.frame < first) | (locs.frame > last)
    if not outside.any():
        return outside
    o = locs.frame_origin
    covers = f"the drift covers frames {first + o}..{last + o}"
    data = f"the localizations' frames {locs.first_frame + o}..{locs.last_frame + o}"
    numbering = f"(numbering of the localization file, first frame = {o})"
    if outside.all():
        raise DriftCoverageError(
            f"{covers} and {data} {numbering} have no frame in common; it is the drift of another file or in "
            "another frame numbering (a drift CSV states its numbering in its first line: '# ... frame_origin=N')"
        )
    frames_out = int(np.unique(locs.frame[outside]).size)
    summary = (
        f"{covers} of {data} {numbering}: {int(outside.sum()):,} of {len(locs):,} localizations in "
        f"{frames_out:,} frames lie outside"
    )
    if extrapolate is None:
        raise DriftCoverageError(
            f"{summary}; use the drift estimated on this file, or pass extrapolate='hold' or 'linear' "
            "(--extrapolate hold|linear on the command line) to extend it"
        )
    warnings.warn(f"{summary}; the drift is extrapolated there ({extrapolate})", stacklevel=3)
    return outside


def _linear_ends(drift: DriftResult, frames: np.ndarray, *, axes: tuple[str, ...]) -> np.ndarray:
    """Drift at frames beyond either end, continuing the least-squares slope of that end's last frames."""
    out = np.zeros((len(frames), len(axes)))
    ends = (
        (frames < drift.frames[0], drift.frames <= drift.frames[0] + EXTRAPOLATION_FIT_FRAMES, 0),
        (frames > drift.frames[-1], drift.frames >= drift.frames[-1] - EXTRAPOLATION_FIT_FRAMES, -1),
    )
    for rows, fit, end in ends:
        if not rows.any():
            continue
        t = drift.frames[fit].astype(float)
        for j, name in enumerate(axes):
            if name not in drift.axes:
                continue
            values = drift.axis(name)
            slope = np.polyfit(t, values[fit], 1)[0] if len(t) > 1 else 0.0
            out[rows, j] = values[end] + slope * (frames[rows] - drift.frames[end])
    return out


def _plain(value: Any) -> Any:
    """Convert numpy scalars/arrays to plain Python for YAML/JSON metadata."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return str(value)
