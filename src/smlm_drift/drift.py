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
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from smlm_drift.table import LocalizationTable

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
        origin = self.frame_origin if frame_origin is None else frame_origin
        data: dict[str, np.ndarray] = {"frame": self.frames + origin}
        for j, name in enumerate(self.axes):
            data[f"{name}_nm"] = self.drift_nm[:, j]
        if self.std_nm is not None:
            for j, name in enumerate(self.axes):
                data[f"{name}_std_nm"] = self.std_nm[:, j]
        return pd.DataFrame(data)

    def to_csv(self, path: str | os.PathLike, *, frame_origin: int | None = None) -> None:
        """Write the drift as CSV (see :meth:`to_dataframe`), atomically."""
        from smlm_drift.io._atomic import atomic_path

        with atomic_path(path) as tmp:
            self.to_dataframe(frame_origin=frame_origin).to_csv(tmp, index=False)

    def __repr__(self) -> str:
        span = np.ptp(self.drift_nm, axis=0)
        spans = ", ".join(f"{a}: {s:.1f} nm" for a, s in zip(self.axes, span))
        return (
            f"DriftResult(method={self.method!r}, frames {self.frames[0]}..{self.frames[-1]}, "
            f"range {spans}, std={'yes' if self.std_nm is not None else 'no'}, {self.seconds:.3g} s)"
        )


def read_drift_csv(path: str | os.PathLike, *, frame_origin: int = 0) -> DriftResult:
    """Read a drift CSV written by :meth:`DriftResult.to_csv` or ``smlm-drift estimate``.

    Parameters
    ----------
    path : path-like
        CSV with a ``frame`` column and ``x_nm``, ``y_nm`` (optionally ``z_nm`` and
        ``*_std_nm``) columns.
    frame_origin : int
        Number of the first frame in the CSV's numbering (0 or 1); use the one of
        the localization file the drift belongs to.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"drift file {path!r} does not exist")
    df = pd.read_csv(path)
    needed = {"frame", "x_nm", "y_nm"}
    if not needed <= set(df.columns):
        raise ValueError(
            f"drift file {path!r} needs columns {sorted(needed)}, found {list(df.columns)}; "
            "write it with `smlm-drift estimate` or DriftResult.to_csv"
        )
    axes = tuple(a for a in _AXES_ALL if f"{a}_nm" in df.columns)
    try:
        frames = df["frame"].to_numpy(dtype=float)
        values = df[[f"{a}_nm" for a in axes]].to_numpy(dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"drift file {path!r} has non-numeric values: {exc}") from None
    if not np.all(np.isfinite(values)) or not np.all(np.isfinite(frames)):
        raise ValueError(f"drift file {path!r} has missing or non-finite values")
    std = None
    if all(f"{a}_std_nm" in df.columns for a in axes):
        std = df[[f"{a}_std_nm" for a in axes]].to_numpy(dtype=float)
    return DriftResult(
        frames=frames.astype(np.int64) - frame_origin,
        drift_nm=values,
        axes=axes,
        std_nm=std,
        method="file",
        parameters={"path": path},
        frame_origin=frame_origin,
    )


def apply_drift(locs: LocalizationTable, drift: DriftResult) -> LocalizationTable:
    """Return a drift-corrected copy of `locs`: ``corrected = observed - d(frame)``.

    The input table is not modified.  Frames outside the range of `drift` take
    the drift of the nearest end.  A 2D drift leaves z unchanged.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations to correct.
    drift : DriftResult
        Estimated drift (0-based frames, nm).

    Returns
    -------
    LocalizationTable
        Same rows and columns; position columns corrected.  Its metadata records
        the correction under ``"drift_correction"``.
    """
    if not isinstance(drift, DriftResult):
        raise TypeError(f"drift must be a DriftResult, got {type(drift).__name__}")
    d = drift.at(locs.frame, axes=locs.axes)
    z = None if not locs.has_z else locs.z_nm - d[:, 2]
    record = {
        "method": drift.method,
        "parameters": {k: _plain(v) for k, v in drift.parameters.items()},
        "frames": [int(drift.frames[0]), int(drift.frames[-1])],
        "axes": list(drift.axes),
        "range_nm": [float(v) for v in np.ptp(drift.drift_nm, axis=0)],
    }
    return locs.with_positions(
        x_nm=locs.x_nm - d[:, 0], y_nm=locs.y_nm - d[:, 1], z_nm=z, metadata={"drift_correction": record}
    )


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
