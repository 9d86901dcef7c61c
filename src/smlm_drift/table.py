"""The immutable localization table shared by readers, estimators and writers.

Inside the package positions are in nm and frames are 0-based integers
(docs/algorithms.md, Conventions).  A table also keeps every column of the file it was
read from, under the file's own names and units, so that writers can reproduce
the file exactly (round trip) and only the corrected position columns change.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:  # pandas loads when a table becomes a data frame, not with every table
    import pandas as pd

__all__ = ["LocalizationTable", "ROLES"]

#: Canonical roles a file column can play; every other column is carried along.
ROLES = ("frame", "x", "y", "z", "uncertainty")
#: Frame numbers beyond this are not exact as float64 (and fit no acquisition).
MAX_FRAME_NUMBER = 2.0**53


def _frozen(array: npt.ArrayLike, dtype: Any = None) -> np.ndarray:
    out = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def _read_only(array: np.ndarray) -> np.ndarray:
    """`array`, made here and referenced nowhere else, frozen without a copy."""
    array.setflags(write=False)
    return array


def _in_nm(values: np.ndarray, scale: float) -> np.ndarray:
    """``values.astype(float) * scale`` as a new array, in one copy (a factor of 1 changes no float)."""
    out = values.astype(float)
    if scale != 1.0:
        out *= scale
    return out


@dataclass(frozen=True, eq=False)
class LocalizationTable:
    """A table of single-molecule localizations.

    Build one with :meth:`from_arrays` (simulations, scripts) or get one from
    :func:`smlm_drift.read_localizations`.  Instances are immutable: every array is
    read-only and operations such as :func:`smlm_drift.apply_drift` return a new
    table.

    Attributes
    ----------
    columns : Mapping[str, ndarray]
        Every column as it is stored in the file: the file's own names, order,
        units and frame numbering.  Position columns of a corrected table hold the
        corrected values, converted back to the file's unit.
    roles : Mapping[str, str]
        Which file column plays which role (``"frame"``, ``"x"``, ``"y"``, ``"z"``,
        ``"uncertainty"``).
    scale_to_nm : Mapping[str, float]
        Factor that converts the file's unit of each position role to nm
        (1.0 for nm, the pixel size for camera pixels, 1000 for µm).
    frame_origin : int
        Number of the first frame in the file's numbering (1 for ThunderSTORM and
        SMAP, 0 for Picasso and DECODE).
    pixel_size_nm : float or None
        Camera pixel size in nm, when known.
    n_frames : int or None
        Number of frames in the acquisition, when the file says so; otherwise
        ``frame.max() + 1``.
    source_format : str
        Name of the format the table was read from (``"memory"`` for tables built
        in Python).
    source_path : str or None
        File the table was read from.
    metadata : Mapping[str, Any]
        Format-specific metadata (e.g. the Picasso YAML documents).
    uncertainty_from : tuple of str
        File columns the per-localization uncertainty was derived from when it is
        not a column of its own (Picasso's ``lpx``, ``lpy``).
    """

    columns: Mapping[str, np.ndarray]
    roles: Mapping[str, str]
    scale_to_nm: Mapping[str, float]
    frame_origin: int = 0
    pixel_size_nm: float | None = None
    n_frames: int | None = None
    source_format: str = "memory"
    source_path: str | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    uncertainty_from: tuple[str, ...] = ()
    _derived: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        cols = {str(k): _frozen(v) for k, v in self.columns.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) > 1:
            raise ValueError(f"all columns must have the same length, got lengths {sorted(lengths)}")
        for role in ("frame", "x", "y"):
            if role not in self.roles:
                raise ValueError(f"a localization table needs a {role!r} column; roles given: {dict(self.roles)}")
        for role, factor in self.scale_to_nm.items():
            if isinstance(factor, bool) or not (np.isfinite(factor) and factor > 0):
                raise ValueError(f"scale_to_nm[{role!r}] must be a finite number greater than 0, got {factor!r}")
        for role, name in self.roles.items():
            if role not in ROLES:
                raise ValueError(f"unknown role {role!r}; known roles are {ROLES}")
            if name not in cols:
                raise ValueError(f"role {role!r} names column {name!r}, which is not among {list(cols)}")
        object.__setattr__(self, "columns", MappingProxyType(cols))
        object.__setattr__(self, "roles", MappingProxyType(dict(self.roles)))
        object.__setattr__(self, "scale_to_nm", MappingProxyType(dict(self.scale_to_nm)))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))
        object.__setattr__(self, "uncertainty_from", tuple(self.uncertainty_from))
        object.__setattr__(self, "_derived", MappingProxyType(self._derive()))

    # ------------------------------------------------------------------ build
    @classmethod
    def from_arrays(
        cls,
        *,
        frame: npt.ArrayLike,
        x_nm: npt.ArrayLike,
        y_nm: npt.ArrayLike,
        z_nm: npt.ArrayLike | None = None,
        uncertainty_nm: npt.ArrayLike | None = None,
        extra: Mapping[str, npt.ArrayLike] | None = None,
        pixel_size_nm: float | None = None,
        n_frames: int | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> LocalizationTable:
        """Build a table from arrays in the package's units.

        Parameters
        ----------
        frame : array_like of int, shape (n_locs,)
            0-based frame index of each localization.
        x_nm, y_nm : array_like of float, shape (n_locs,)
            Positions in nm.
        z_nm : array_like of float, shape (n_locs,), optional
            Axial positions in nm.
        uncertainty_nm : array_like of float, shape (n_locs,), optional
            Lateral localization precision (standard deviation per axis) in nm.
        extra : mapping of str to array_like, optional
            Further columns to carry along (e.g. ``photons``).
        pixel_size_nm : float, optional
            Camera pixel size in nm.
        n_frames : int, optional
            Number of frames of the acquisition (defaults to ``max(frame) + 1``).
        metadata : mapping, optional
            Free-form metadata kept with the table.
        """
        frame = np.asarray(frame)
        columns: dict[str, np.ndarray] = {"frame": _as_frames(frame, "frame")}
        roles = {"frame": "frame", "x": "x [nm]", "y": "y [nm]"}
        columns["x [nm]"] = np.asarray(x_nm, dtype=float)
        columns["y [nm]"] = np.asarray(y_nm, dtype=float)
        if z_nm is not None:
            columns["z [nm]"] = np.asarray(z_nm, dtype=float)
            roles["z"] = "z [nm]"
        if uncertainty_nm is not None:
            columns["uncertainty [nm]"] = np.asarray(uncertainty_nm, dtype=float)
            roles["uncertainty"] = "uncertainty [nm]"
        for name, values in (extra or {}).items():
            if name in columns:
                raise ValueError(f"extra column {name!r} clashes with a position column; rename it")
            columns[name] = np.asarray(values)
        return cls(
            columns=columns,
            roles=roles,
            scale_to_nm={role: 1.0 for role in ("x", "y", "z", "uncertainty") if role in roles},
            frame_origin=0,
            pixel_size_nm=pixel_size_nm,
            n_frames=n_frames,
            metadata=metadata or {},
        )

    def _derive(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        frame = self.columns[self.roles["frame"]]
        # each array made here is new: frozen without a copy
        out["frame"] = _read_only(_as_frames(frame, self.roles["frame"]) - int(self.frame_origin))  # int64
        for role in ("x", "y", "z"):
            if role in self.roles:
                out[role] = _read_only(_in_nm(self.columns[self.roles[role]], self.scale_to_nm.get(role, 1.0)))
        if "uncertainty" in self.roles:
            raw = self.columns[self.roles["uncertainty"]]
            out["uncertainty"] = _read_only(_in_nm(raw, self.scale_to_nm.get("uncertainty", 1.0)))
        elif self.uncertainty_from:
            parts = [self.columns[c].astype(float) for c in self.uncertainty_from]
            rms = np.sqrt(np.mean(np.square(parts), axis=0))
            out["uncertainty"] = _frozen(rms * self.scale_to_nm.get("uncertainty", 1.0))
        return out

    # ------------------------------------------------------------- accessors
    def __len__(self) -> int:
        return len(self._derived["frame"])

    @property
    def frame(self) -> np.ndarray:
        """0-based frame index of each localization, shape (n_locs,)."""
        return self._derived["frame"]

    @property
    def x_nm(self) -> np.ndarray:
        """x positions in nm, shape (n_locs,)."""
        return self._derived["x"]

    @property
    def y_nm(self) -> np.ndarray:
        """y positions in nm, shape (n_locs,)."""
        return self._derived["y"]

    @property
    def z_nm(self) -> np.ndarray | None:
        """z positions in nm, shape (n_locs,), or None for 2D data."""
        return self._derived.get("z")

    @property
    def uncertainty_nm(self) -> np.ndarray | None:
        """Lateral localization precision in nm, shape (n_locs,), or None."""
        return self._derived.get("uncertainty")

    @property
    def has_z(self) -> bool:
        return "z" in self._derived

    @property
    def axes(self) -> tuple[str, ...]:
        """Position axes present: ``("x", "y")`` or ``("x", "y", "z")``."""
        return ("x", "y", "z") if self.has_z else ("x", "y")

    def positions_nm(self, axes: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions in nm as an array of shape (n_locs, n_axes), column-major: each axis contiguous, so that
        the per-axis reductions (``min(axis=0)``, ``mean(axis=0)``) read it 10-30x faster than row-major."""
        axes = self.axes if axes is None else axes
        out = np.empty((len(self), len(axes)), order="F")
        for j, a in enumerate(axes):
            out[:, j] = self._derived[a]
        return out

    @property
    def frame_count(self) -> int:
        """Number of frames: the file's count when known, else ``max(frame) + 1``."""
        last = int(self.frame.max()) + 1 if len(self) else 0
        return max(int(self.n_frames or 0), last)

    @property
    def first_frame(self) -> int:
        return int(self.frame.min())

    @property
    def last_frame(self) -> int:
        return int(self.frame.max())

    @property
    def extra_columns(self) -> tuple[str, ...]:
        """File columns that play no role (carried along untouched)."""
        used = set(self.roles.values())
        return tuple(c for c in self.columns if c not in used)

    # ------------------------------------------------------------ transforms
    def with_positions(
        self,
        *,
        x_nm: npt.ArrayLike,
        y_nm: npt.ArrayLike,
        z_nm: npt.ArrayLike | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> LocalizationTable:
        """Return a copy with new positions (nm); every other column unchanged, except the copies of a
        position in other units the reader found (``metadata["position_copies"]``: column name ->
        ``(role, nm per unit)``, e.g. SMAP's ``xpix`` beside ``xnm``), which move with it."""
        cols = dict(self.columns)
        new = {"x": x_nm, "y": y_nm}
        if z_nm is not None:
            if not self.has_z:
                raise ValueError("z_nm given but the table has no z column")
            new["z"] = z_nm
        for role, values in new.items():
            values = np.asarray(values, dtype=float)
            if values.shape != (len(self),):
                raise ValueError(f"{role}_nm must have shape ({len(self)},), got {values.shape}")
            name = self.roles[role]
            raw = values / self.scale_to_nm.get(role, 1.0)
            old_dtype = self.columns[name].dtype
            cols[name] = raw.astype(old_dtype) if np.issubdtype(old_dtype, np.floating) else raw
        for column, (role, nm_per_unit) in dict(self.metadata.get("position_copies") or {}).items():
            if role not in new or column not in cols or column == self.roles.get(role):
                continue
            shift = (np.asarray(new[role], dtype=float) - self._derived[role]) / float(nm_per_unit)
            copy = self.columns[column]
            cols[column] = (copy + shift).astype(copy.dtype) if np.issubdtype(copy.dtype, np.floating) else copy + shift
        return self._replace(columns=cols, metadata={**self.metadata, **(metadata or {})})

    def take(self, index: npt.ArrayLike) -> LocalizationTable:
        """Return the rows selected by an integer index or boolean mask."""
        index = np.asarray(index)
        return self._replace(columns={k: v[index] for k, v in self.columns.items()})

    def _replace(self, **changes: Any) -> LocalizationTable:
        # the derived arrays are recomputed by __post_init__ from the new columns
        return dataclasses.replace(self, **changes)

    def to_dataframe(self) -> pd.DataFrame:
        """Canonical columns (``frame`` 0-based, ``x_nm``, ``y_nm``[, ``z_nm``,
        ``uncertainty_nm``]) followed by every other file column."""
        import pandas as pd

        data: dict[str, np.ndarray] = {"frame": self.frame, "x_nm": self.x_nm, "y_nm": self.y_nm}
        if self.has_z:
            data["z_nm"] = self.z_nm
        if self.uncertainty_nm is not None:
            data["uncertainty_nm"] = self.uncertainty_nm
        for name in self.extra_columns:
            key = name if name not in data else f"{name} (file)"
            data[key] = self.columns[name]
        return pd.DataFrame({k: np.array(v) for k, v in data.items()})

    def __repr__(self) -> str:
        dims = "3D" if self.has_z else "2D"
        return (
            f"LocalizationTable({len(self)} localizations, {dims}, frames "
            f"{self.first_frame if len(self) else '-'}..{self.last_frame if len(self) else '-'} (0-based), "
            f"format={self.source_format!r}, columns={list(self.columns)})"
        )


def _as_frames(values: np.ndarray, name: str) -> np.ndarray:
    """Validate frame numbers (integer valued, finite) and return them as int64."""
    values = np.asarray(values)
    if values.dtype.kind == "u" and values.size and values.max() > np.iinfo(np.int64).max:
        raise ValueError(f"frame column {name!r} holds {values.max()}, beyond any frame number; fix that row")
    if values.dtype.kind in "iu":
        return values.astype(np.int64)
    if values.dtype.kind != "f":
        raise ValueError(f"frame column {name!r} must be numeric, got dtype {values.dtype}")
    if not np.all(np.isfinite(values)):
        bad = int(np.count_nonzero(~np.isfinite(values)))
        raise ValueError(f"frame column {name!r} has {bad} missing or non-finite values; remove those rows")
    if values.size and np.abs(values).max() > MAX_FRAME_NUMBER:
        row = int(np.argmax(np.abs(values)))
        raise ValueError(f"frame column {name!r} holds {values[row]:g} at row {row}, beyond any frame number "
                         f"(over {MAX_FRAME_NUMBER:.2g}); fix that row")
    rounded = np.rint(values)
    if np.any(rounded != values):
        first = int(np.flatnonzero(rounded != values)[0])
        raise ValueError(
            f"frame column {name!r} must hold whole numbers, got {float(values[first])!r} at row {first}; "
            "check that the right column is used as frame"
        )
    return rounded.astype(np.int64)
