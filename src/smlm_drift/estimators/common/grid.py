"""One 2D grid in nm and the histogram of positions on it (renders, correlation images, SMSS densities)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

__all__ = ["Grid", "make_grid", "histogram_grid"]


@dataclass(frozen=True)
class Grid:
    """A regular grid of square pixels: the corner of pixel ``[0, 0]`` at ``(x0, y0)`` nm, `pixel_nm` per
    pixel, ``ny`` rows (y) by ``nx`` columns (x)."""

    x0: float
    y0: float
    pixel_nm: float
    ny: int
    nx: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    def cells(self, xy_nm: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Row and column ``(iy, ix)`` (int64, unbounded) of the pixel holding each position of `xy_nm`
        (shape (n, 2), x then y)."""
        xy = np.asarray(xy_nm, dtype=float)
        iy, ix = self.coordinate(xy[:, 1], axis=1), self.coordinate(xy[:, 0], axis=0)
        np.floor(iy, out=iy)
        np.floor(ix, out=ix)
        return iy.astype(np.int64), ix.astype(np.int64)

    def coordinate(self, values_nm: np.ndarray, *, axis: int, minus_nm: np.ndarray | None = None,
                   out: np.ndarray | None = None) -> np.ndarray:
        """Continuous pixel coordinate ``((values_nm - minus_nm) - origin) / pixel_nm`` (n,) along `axis`
        (0: x, origin ``x0``; 1: y, origin ``y0``), computed in one buffer (`out`, if given): the same values
        as the expression without its temporaries (on 9 M localizations the smoother's coordinates took 0.02
        instead of 0.41 s, its histogram 0.64 instead of 0.80 s)."""
        origin = self.x0 if axis == 0 else self.y0
        if minus_nm is None:
            out = np.subtract(values_nm, origin, out=out)
        else:
            out = np.subtract(values_nm, minus_nm, out=out)
            out -= origin
        out /= self.pixel_nm
        return out


def make_grid(xy_nm: np.ndarray, *, pixel_nm: float, pad_nm: float, fft_sizes: bool = False) -> Grid:
    """Grid covering the bounding box of `xy_nm` (shape (n, 2)) plus `pad_nm` on every side.

    With `fft_sizes` the sides are rounded up to sizes for which a real FFT is fast
    (:func:`scipy.fft.next_fast_len`).
    """
    lo = xy_nm.min(axis=0) - pad_nm
    hi = xy_nm.max(axis=0) + pad_nm
    nx = int(np.ceil((hi[0] - lo[0]) / pixel_nm)) + 1
    ny = int(np.ceil((hi[1] - lo[1]) / pixel_nm)) + 1
    if fft_sizes:
        from scipy import fft

        nx, ny = fft.next_fast_len(nx, real=True), fft.next_fast_len(ny, real=True)
    return Grid(float(lo[0]), float(lo[1]), float(pixel_nm), ny, nx)


def histogram_grid(xy_nm: np.ndarray, grid: Grid, *, weights: np.ndarray | None = None,
                   outside: Literal["clip", "drop"] = "clip") -> np.ndarray:
    """Counts (or summed `weights`) of the positions `xy_nm` (shape (n, 2)) in the pixels of `grid`,
    float64 of shape (ny, nx).

    Positions outside the grid fall in the border pixels (``outside="clip"``) or are left out
    (``"drop"``).
    """
    iy, ix = grid.cells(xy_nm)  # fresh arrays: clipped and combined in place
    if outside == "clip":
        np.clip(ix, 0, grid.nx - 1, out=ix)
        np.clip(iy, 0, grid.ny - 1, out=iy)
    elif outside == "drop":
        keep = (ix >= 0) & (ix < grid.nx) & (iy >= 0) & (iy < grid.ny)
        ix, iy = ix[keep], iy[keep]
        weights = None if weights is None else np.asarray(weights, dtype=float)[keep]
    else:
        raise ValueError(f"outside must be 'clip' or 'drop', got {outside!r}")
    iy *= grid.nx
    iy += ix
    counts = np.bincount(iy, weights=weights, minlength=grid.ny * grid.nx)
    return counts.astype(float, copy=False).reshape(grid.ny, grid.nx)
