"""From drift at segment centres to drift at every frame."""

from __future__ import annotations

import numpy as np

__all__ = ["segments_to_frames"]

#: Frames repeated on average more than this many times (one per localization) are evaluated once per frame.
REPEATS_FOR_TABLE = 4


def segments_to_frames(centres: np.ndarray, values: np.ndarray, frames: np.ndarray, *, kind: str = "cubic") -> np.ndarray:
    """Interpolate per-segment drift to every frame.

    Parameters
    ----------
    centres : ndarray, shape (n_segments,)
        Frame at which each segment's drift applies (its mean frame), increasing.
    values : ndarray, shape (n_segments, n_axes)
        Drift of each segment (nm).
    frames : ndarray, shape (n_frames,)
        Frames to evaluate.
    kind : {"cubic", "linear"}
        Cubic spline (not-a-knot; natural for 3 points) between the centres, or
        piecewise linear.  Beyond the first/last centre the drift continues
        linearly with the slope of the end interval (the ends are not fitted by
        the cubic, which would swing).

    Returns
    -------
    ndarray, shape (n_frames, n_axes)
    """
    from scipy.interpolate import CubicSpline

    centres = np.asarray(centres, dtype=float)
    values = np.asarray(values, dtype=float)
    if kind not in ("cubic", "linear"):
        raise ValueError(f"interpolation must be 'cubic' or 'linear', got {kind!r}")
    whole = np.asarray(frames)
    if whole.dtype.kind in "iu" and len(whole) > REPEATS_FOR_TABLE * 2 and len(centres) > 1:
        lo, hi = int(whole.min()), int(whole.max())
        if len(whole) > REPEATS_FOR_TABLE * (hi - lo + 1):
            # a localization's frame, many per frame: each frame evaluated once (the same values: the
            # interpolation is pointwise), then looked up
            table = segments_to_frames(centres, values, np.arange(lo, hi + 1, dtype=float), kind=kind)
            return _looked_up(table, whole - lo if lo else whole)
    frames = np.asarray(frames, dtype=float)
    if len(centres) == 1:
        return np.repeat(values[:1], len(frames), axis=0)
    if kind == "cubic" and len(centres) >= 3:
        spline = CubicSpline(centres, values, axis=0, bc_type="natural" if len(centres) == 3 else "not-a-knot")
        out = spline(np.clip(frames, centres[0], centres[-1]))
    else:
        out = np.column_stack([np.interp(frames, centres, values[:, j]) for j in range(values.shape[1])])
    slope_lo = (values[1] - values[0]) / (centres[1] - centres[0])
    slope_hi = (values[-1] - values[-2]) / (centres[-1] - centres[-2])
    before, after = frames < centres[0], frames > centres[-1]
    out[before] = values[0] + (frames[before] - centres[0])[:, None] * slope_lo
    out[after] = values[-1] + (frames[after] - centres[-1])[:, None] * slope_hi
    return out


def _looked_up(table: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``table[index]`` (len(index), n_axes) gathered axis by axis into a column-major array: on 9 M
    localizations 3x faster than the row gather, and the subtraction from a table's (column-major) positions
    that usually follows 2x."""
    out = np.empty((len(index), table.shape[1]), order="F")
    for j in range(table.shape[1]):
        np.take(table[:, j], index, out=out[:, j], mode="clip")  # valid indices; "raise" buffers `out`
    return out
