"""One acquisition saved as several files: a long movie in parts, or movies of one field between
which the stage was re-registered.

- ``continuous``: the files are one time series.  Frames are renumbered in order (file ``i`` starts
  where file ``i - 1`` ended), one drift is estimated across the boundaries, and each file gets its
  part of it, so the drift a file starts with is the drift the previous one ended with.
- ``registered``: each file has a drift of its own plus one constant offset (the stage moved between
  files).  Each file's drift is estimated on its own; the offsets are then measured between every
  pair of corrected renders (FFT cross-correlation, sub-pixel peak) and solved jointly by least
  squares, so all files land in the frame of reference of the first file's first frame.

Either way ``apply_acquisition_drift`` puts every file into that one frame of reference.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.table import LocalizationTable

__all__ = [
    "AcquisitionDrift",
    "AcquisitionMode",
    "estimate_acquisition_drift",
    "apply_acquisition_drift",
    "default_register_pixel_nm",
    "DEFAULT_MAX_OFFSET_NM",
]

AcquisitionMode = Literal["continuous", "registered"]

#: Largest offset between two files that ``registered`` searches for (nm): a stage re-registration
#: error of a few hundred nm, with room to spare.
DEFAULT_MAX_OFFSET_NM = 2000.0
#: Largest render side (pixels) for registration; coarser pixels beyond it (memory and FFT time).
MAX_REGISTER_SIDE_PIXELS = 4096
#: Peak height above the window's mean, in standard deviations of the correlation, below which a pair is
#: reported as not registered: measured 20-70 for true matches of the simulated presets, 3-15 for windows
#: that did not contain the true offset.
MIN_REGISTER_SIGNIFICANCE = 10.0


@dataclass(frozen=True, eq=False)
class AcquisitionDrift:
    """Drift of every file of one acquisition, in one frame of reference.

    Attributes
    ----------
    mode : {"continuous", "registered"}
        How the files relate (see the module docstring).
    drifts : tuple of DriftResult
        One per file, over the file's own 0-based frames; ``drifts[i].drift_nm`` includes the file's
        offset, so ``apply_drift(tables[i], drifts[i])`` lands in the common frame of reference
        (the sample position at the first frame of the first file).
    offsets_nm : ndarray of shape (n_files, n_axes)
        Drift at each file's first frame in that frame of reference: the drift carried across the
        boundaries (``continuous``) or the measured constant offset (``registered``); row 0 is zero.
    frame_starts : ndarray of int, shape (n_files,)
        First frame of each file in the renumbered series (``continuous``; cumulative frame counts).
    diagnostics : Mapping
        ``registered``: ``pair_shifts_nm`` (i, j, dx, dy), ``register_pixel_nm``, ``residual_nm``.
    """

    mode: str
    drifts: tuple[DriftResult, ...]
    offsets_nm: np.ndarray
    frame_starts: np.ndarray
    diagnostics: Any = field(default_factory=dict)

    def __post_init__(self) -> None:
        offsets = np.array(self.offsets_nm, dtype=float)
        starts = np.array(self.frame_starts, dtype=np.int64)
        offsets.setflags(write=False)
        starts.setflags(write=False)
        object.__setattr__(self, "drifts", tuple(self.drifts))
        object.__setattr__(self, "offsets_nm", offsets)
        object.__setattr__(self, "frame_starts", starts)
        object.__setattr__(self, "diagnostics", MappingProxyType(dict(self.diagnostics)))


def _check_tables(tables: Sequence[LocalizationTable], mode: str) -> list[LocalizationTable]:
    tables = list(tables)
    if mode not in ("continuous", "registered"):
        raise ValueError(f"mode must be 'continuous' or 'registered', got {mode!r}")
    if len(tables) < 2:
        raise ValueError(f"an acquisition in several files needs at least 2 tables, got {len(tables)}")
    for i, table in enumerate(tables):
        if not isinstance(table, LocalizationTable):
            raise TypeError(f"tables[{i}] must be a LocalizationTable, got {type(table).__name__}")
        if len(table) == 0:
            raise ValueError(f"tables[{i}] ({table.source_path or 'in memory'}) holds no localizations")
    if len({t.has_z for t in tables}) > 1:
        raise ValueError("some tables have z and others not; correct them as one acquisition only when all are 3D "
                         "or all 2D")
    return tables


def estimate_acquisition_drift(
    tables: Sequence[LocalizationTable],
    *,
    mode: AcquisitionMode,
    method: str = "auto",
    register_pixel_nm: float | None = None,
    max_offset_nm: float = DEFAULT_MAX_OFFSET_NM,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> AcquisitionDrift:
    """Estimate the drift of an acquisition saved as several files.

    Parameters
    ----------
    tables : sequence of LocalizationTable
        The files in acquisition order (at least two); each with its own 0-based frames.
    mode : {"continuous", "registered"}
        ``continuous``: one time series, frames renumbered in order; ``registered``: a drift per
        file plus one constant offset per file.
    method : str
        Estimator (``"auto"`` or a name of ``smlm_drift.METHODS``), as in :func:`smlm_drift.estimate_drift`.
    register_pixel_nm : float, optional
        ``registered``: render pixel for the registration (default :func:`default_register_pixel_nm`).
    max_offset_nm : float
        ``registered``: largest offset between two files searched for, in nm.
    progress : callable(done, total), optional
        Called as the estimates proceed; raise from it to cancel.
    **options
        Options of `method`.

    Returns
    -------
    AcquisitionDrift
    """
    tables = _check_tables(tables, mode)
    if not (max_offset_nm > 0):
        raise ValueError(f"max_offset_nm must be > 0, got {max_offset_nm}")
    if register_pixel_nm is not None and not (register_pixel_nm > 0):
        raise ValueError(f"register_pixel_nm must be > 0, got {register_pixel_nm}")
    counts = np.array([t.frame_count for t in tables], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    if mode == "continuous":
        return _continuous(tables, starts, method=method, progress=progress, options=options)
    return _registered(tables, starts, method=method, pixel_nm=register_pixel_nm, max_offset_nm=max_offset_nm,
                       progress=progress, options=options)


def apply_acquisition_drift(tables: Sequence[LocalizationTable], drift: AcquisitionDrift) -> list[LocalizationTable]:
    """Corrected copies of `tables`, all in the frame of reference of the first file's first frame."""
    tables = list(tables)
    if len(tables) != len(drift.drifts):
        raise ValueError(f"{len(tables)} tables but the acquisition drift has {len(drift.drifts)} files")
    return [apply_drift(t, d) for t, d in zip(tables, drift.drifts)]


# --------------------------------------------------------------------------- continuous
def _continuous(tables, starts, *, method, progress, options) -> AcquisitionDrift:
    from smlm_drift.estimators import estimate_drift

    uncertainty = None
    if all(t.uncertainty_nm is not None for t in tables):
        uncertainty = np.concatenate([t.uncertainty_nm for t in tables])
    joint = LocalizationTable.from_arrays(
        frame=np.concatenate([t.frame + s for t, s in zip(tables, starts)]),
        x_nm=np.concatenate([t.x_nm for t in tables]),
        y_nm=np.concatenate([t.y_nm for t in tables]),
        z_nm=np.concatenate([t.z_nm for t in tables]) if tables[0].has_z else None,
        uncertainty_nm=uncertainty,
        pixel_size_nm=tables[0].pixel_size_nm,
        n_frames=int(starts[-1] + tables[-1].frame_count),
    )
    result = estimate_drift(joint, method=method, progress=progress, **options)
    drifts, offsets = [], []
    for i, (table, start) in enumerate(zip(tables, starts)):
        inside = (result.frames >= start + table.first_frame) & (result.frames <= start + table.last_frame)
        if not inside.any():  # a file whose frames the estimate does not reach: the nearest end's drift
            frames = np.arange(table.first_frame, table.last_frame + 1)
            values, std = result.at(frames + start), None
        else:
            frames = result.frames[inside] - start
            values = result.drift_nm[inside]
            std = None if result.std_nm is None else result.std_nm[inside]
        parameters = {**result.parameters, "acquisition": "continuous", "file_index": i, "frame_start": int(start)}
        drifts.append(DriftResult(frames=frames, drift_nm=values, axes=result.axes, std_nm=std, method=result.method,
                                  parameters=parameters, seconds=result.seconds, frame_origin=table.frame_origin))
        offsets.append(result.at([start + table.first_frame])[0])
    offsets = np.array(offsets) - offsets[0]
    return AcquisitionDrift(mode="continuous", drifts=tuple(drifts), offsets_nm=offsets, frame_starts=starts,
                            diagnostics={"joint": result})


# --------------------------------------------------------------------------- registered
def default_register_pixel_nm(tables: Sequence[LocalizationTable]) -> float:
    """Render pixel for registering files: twice the median localization precision, 10–50 nm
    (20 nm without precisions); the sub-pixel peak makes the offset far finer than the pixel."""
    values = [t.uncertainty_nm for t in tables if t.uncertainty_nm is not None]
    if not values:
        return 20.0
    median = float(np.median(np.concatenate(values)))
    return float(np.clip(2.0 * median, 10.0, 50.0)) if np.isfinite(median) else 20.0


def _registered(tables, starts, *, method, pixel_nm, max_offset_nm, progress, options) -> AcquisitionDrift:
    from smlm_drift.estimators import estimate_drift

    n = len(tables)
    total = n + 1
    estimates = []
    for i, table in enumerate(tables):
        estimates.append(estimate_drift(table, method=method, **options))
        if progress is not None:
            progress(i + 1, total)
    corrected = [apply_drift(t, d).positions_nm(("x", "y")) for t, d in zip(tables, estimates)]
    pixel_nm = default_register_pixel_nm(tables) if pixel_nm is None else float(pixel_nm)
    offsets_xy, pair_shifts, residual, pixel_nm = register_positions(corrected, pixel_nm=pixel_nm,
                                                                       max_offset_nm=max_offset_nm)
    if progress is not None:
        progress(total, total)
    axes = estimates[0].axes
    offsets = np.zeros((n, len(axes)))
    offsets[:, :2] = offsets_xy
    if "z" in axes:
        warnings.warn("registered files: offsets between files are measured in x and y only; z offsets are 0",
                      stacklevel=3)
    drifts = []
    for i, (table, estimate) in enumerate(zip(tables, estimates)):
        parameters = {**estimate.parameters, "acquisition": "registered", "file_index": i,
                      "offset_nm": [float(v) for v in offsets[i]]}
        drifts.append(estimate.replace(drift_nm=estimate.drift_nm - estimate.drift_nm[0] + offsets[i],
                                       parameters=parameters, frame_origin=table.frame_origin))
    return AcquisitionDrift(mode="registered", drifts=tuple(drifts), offsets_nm=offsets, frame_starts=starts,
                            diagnostics={"pair_shifts_nm": pair_shifts, "register_pixel_nm": pixel_nm,
                                         "residual_nm": residual})


def register_positions(
    positions_nm: Sequence[np.ndarray], *, pixel_nm: float, max_offset_nm: float
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Constant offsets of point sets of one sample, from every pair's render cross-correlation.

    Parameters
    ----------
    positions_nm : sequence of ndarray of shape (n_locs_i, 2)
        (x, y) in nm of each set (drift-corrected files).
    pixel_nm : float
        Render pixel in nm (coarsened when the field needs more than ``MAX_REGISTER_SIDE_PIXELS``).
    max_offset_nm : float
        Largest offset searched.

    Returns
    -------
    offsets_nm : ndarray of shape (n_sets, 2)
        Offset of each set relative to the first (row 0 is zero): ``set_i ≈ set_0 + offsets_nm[i]``.
    pair_shifts_nm : ndarray of shape (n_pairs, 4)
        Rows ``(i, j, dx, dy)``: measured ``offset_j - offset_i``.
    residual_nm : float
        RMS misfit of the pair shifts to the offsets (0 for two sets; large values mean a pair did not register).
    pixel_nm : float
        The render pixel used.
    """
    from smlm_drift.render import render_histogram

    everything = np.vstack(positions_nm)
    lo = everything.min(axis=0) - max_offset_nm
    hi = everything.max(axis=0) + max_offset_nm
    pixel_nm = max(pixel_nm, float(np.max(hi - lo)) / MAX_REGISTER_SIDE_PIXELS)
    region = (lo[0], hi[0], lo[1], hi[1])
    spectra = []
    for xy in positions_nm:
        image = render_histogram(xy, pixel_nm=pixel_nm, blur_nm=pixel_nm, region_nm=region).image
        spectra.append(np.fft.rfft2(image - image.mean()))
    shape = image.shape
    reach = int(np.ceil(max_offset_nm / pixel_nm))
    n = len(positions_nm)
    rows, shifts, doubts = [], [], []
    for i in range(n):
        for j in range(i + 1, n):
            corr = np.fft.irfft2(np.conj(spectra[i]) * spectra[j], s=shape)
            dy, dx, significance, edge = _subpixel_peak(corr, reach)
            shifts.append((dx * pixel_nm, dy * pixel_nm))
            rows.append((i, j))
            if edge:
                doubts.append(f"files {i} and {j}: peak at the edge of the +-{max_offset_nm:g} nm search window")
            elif significance < MIN_REGISTER_SIGNIFICANCE:
                doubts.append(f"files {i} and {j}: weak peak ({significance:.1f} std above the mean, "
                              f"< {MIN_REGISTER_SIGNIFICANCE:g})")
    design = np.zeros((len(rows), n - 1))
    for k, (i, j) in enumerate(rows):
        if j > 0:
            design[k, j - 1] += 1.0
        if i > 0:
            design[k, i - 1] -= 1.0
    measured = np.array(shifts)
    solution = np.linalg.lstsq(design, measured, rcond=None)[0]
    offsets = np.vstack([np.zeros(2), solution])
    residual = float(np.sqrt(np.mean((design @ solution - measured) ** 2)))
    if residual > pixel_nm:
        doubts.append(f"the pair shifts disagree by {residual:.1f} nm RMS (> the {pixel_nm:.3g} nm pixel)")
    if doubts:
        warnings.warn(
            "registering the files may have failed: " + "; ".join(doubts) + ". Check that the files show the same "
            "field, or pass a larger max_offset_nm", stacklevel=4,
        )
    pair_shifts = np.column_stack([np.array(rows, dtype=float), measured])
    return offsets, pair_shifts, residual, pixel_nm


def _subpixel_peak(corr: np.ndarray, reach: int) -> tuple[float, float, float, bool]:
    """(dy, dx) in pixels of the largest value of a circular correlation within ``|shift| <= reach``,
    refined by a Gaussian (log-parabola) fit through the peak and its neighbours on each axis; then the
    peak's significance (height above the window mean in standard deviations) and whether it lies on
    the window's edge."""
    window = np.fft.fftshift(corr)
    cy, cx = window.shape[0] // 2, window.shape[1] // 2
    sub = window[cy - reach: cy + reach + 1, cx - reach: cx + reach + 1]
    py, px = np.unravel_index(int(np.argmax(sub)), sub.shape)
    edge = py in (0, sub.shape[0] - 1) or px in (0, sub.shape[1] - 1)
    spread = float(sub.std())
    significance = float((sub[py, px] - sub.mean()) / spread) if spread > 0 else 0.0
    refined = []
    for values in (sub[max(py - 1, 0): py + 2, px], sub[py, max(px - 1, 0): px + 2]):
        refined.append(_vertex(values) if len(values) == 3 else 0.0)
    return py - reach + refined[0], px - reach + refined[1], significance, edge


def _vertex(values: np.ndarray) -> float:
    """Offset of the vertex of a parabola through three samples (of their logs when all are positive)."""
    v = np.log(values) if np.all(values > 0) else values
    denom = v[0] - 2.0 * v[1] + v[2]
    return 0.0 if denom >= 0 else float(np.clip(0.5 * (v[0] - v[2]) / denom, -0.5, 0.5))
