"""Super-resolution renders: 2D histograms of localizations, optionally blurred."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from smlm_drift.estimators.common.filters import gaussian_filter_2d
from smlm_drift.estimators.common.grid import Grid, histogram_grid
from smlm_drift.extent import outlier_warning, robust_extent_nm
from smlm_drift.table import LocalizationTable

__all__ = ["Render", "render_histogram", "MAX_RENDER_PIXELS"]

#: Largest image a render may allocate (pixels); beyond this ask for a coarser pixel.
MAX_RENDER_PIXELS = 400_000_000


@dataclass(frozen=True, eq=False)
class Render:
    """A rendered image and where it sits in the sample.

    Attributes
    ----------
    image : ndarray of float, shape (n_y, n_x)
        Counts per pixel (blurred when asked); rows are y, columns are x.
    origin_nm : tuple of float
        (y, x) position in nm of the corner of pixel [0, 0].
    pixel_nm : float
        Pixel size in nm.
    """

    image: np.ndarray
    origin_nm: tuple[float, float]
    pixel_nm: float

    @property
    def extent_nm(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) in nm, for ``matplotlib.imshow(extent=...)`` with origin='lower'."""
        y0, x0 = self.origin_nm
        ny, nx = self.image.shape
        return (x0, x0 + nx * self.pixel_nm, y0, y0 + ny * self.pixel_nm)


def render_histogram(
    data: LocalizationTable | npt.ArrayLike,
    *,
    pixel_nm: float,
    blur_nm: float = 0.0,
    region_nm: tuple[float, float, float, float] | None = None,
    weights: npt.ArrayLike | None = None,
) -> Render:
    """Render localizations as a 2D histogram.

    Parameters
    ----------
    data : LocalizationTable or array_like of shape (n_locs, 2)
        Localizations, or their (x, y) positions in nm.
    pixel_nm : float
        Render pixel size in nm.
    blur_nm : float
        Standard deviation of a Gaussian blur in nm (0: none).
    region_nm : (x_min, x_max, y_min, y_max), optional
        Region to render in nm; default the bounding box of the data without
        its far outliers (:func:`smlm_drift.extent.robust_extent_nm`), which are
        left out with a warning that names them.
    weights : array_like of shape (n_locs,), optional
        Weight of each localization (default 1).

    Returns
    -------
    Render
    """
    if not (pixel_nm > 0):
        raise ValueError(f"pixel_nm must be > 0, got {pixel_nm}")
    if blur_nm < 0:
        raise ValueError(f"blur_nm must be >= 0, got {blur_nm}")
    xy = data.positions_nm(("x", "y")) if isinstance(data, LocalizationTable) else np.asarray(data, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"positions must have shape (n_locs, 2), got {xy.shape}")
    if region_nm is None:
        if len(xy) == 0:
            raise ValueError("nothing to render: no localizations and no region_nm")
        extent = robust_extent_nm(xy)
        if extent.n_outside:
            warnings.warn(outlier_warning(extent, xy, axes=("x", "y"), what="the render"), stacklevel=2)
        x0, y0 = np.floor(extent.lo_nm / pixel_nm) * pixel_nm
        x1, y1 = extent.hi_nm
    else:
        x0, x1, y0, y1 = (float(v) for v in region_nm)
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"region_nm must be (x_min, x_max, y_min, y_max) with max > min, got {region_nm}")
    nx = int(np.floor((x1 - x0) / pixel_nm)) + 1
    ny = int(np.floor((y1 - y0) / pixel_nm)) + 1
    if nx * ny > MAX_RENDER_PIXELS:
        raise ValueError(
            f"a render of {nx} x {ny} pixels at pixel_nm={pixel_nm} is too large; use a larger pixel_nm or a region_nm"
        )
    grid = Grid(x0=float(x0), y0=float(y0), pixel_nm=float(pixel_nm), ny=ny, nx=nx)
    image = histogram_grid(xy, grid, weights=None if weights is None else np.asarray(weights, dtype=float),
                           outside="drop")
    if blur_nm > 0:
        image = gaussian_filter_2d(image, blur_nm / pixel_nm)
    return Render(image=image, origin_nm=(float(y0), float(x0)), pixel_nm=float(pixel_nm))
