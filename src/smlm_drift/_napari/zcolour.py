"""Colour by z, the convention of ThunderSTORM and Picasso renders of 3D data: hue from the axial position,
brightness from the density.

Plain numpy; the colour table comes from napari's colormaps, imported when a render is made.
"""

from __future__ import annotations

import numpy as np

from smlm_drift.render import render_histogram
from smlm_drift.table import LocalizationTable

__all__ = ["Z_COLORMAP", "Z_PERCENTILES", "z_limits_nm", "z_colour_render"]

#: Colormap of z (a perceptual rainbow, as ThunderSTORM's and Picasso's z-colour renders).
Z_COLORMAP = "turbo"
#: z range of the colour scale: these percentiles of z, so a few outliers do not wash the colours out.
Z_PERCENTILES = (1.0, 99.0)
#: Brightness saturates at this percentile of the non-empty pixels' density.
BRIGHTNESS_PERCENTILE = 99.5


def z_limits_nm(locs: LocalizationTable) -> tuple[float, float]:
    """z range (nm) the colours span: the 1st to 99th percentile (a 1 nm wide range for flat data)."""
    if not locs.has_z or len(locs) == 0:
        raise ValueError("z_limits_nm needs a table with z; this one is 2D")
    low, high = (float(v) for v in np.percentile(locs.z_nm, Z_PERCENTILES))
    if not high > low:
        low, high = low - 0.5, high + 0.5
    return low, high


def z_colours(z_nm: np.ndarray, limits_nm: tuple[float, float], *, colormap: str = Z_COLORMAP) -> np.ndarray:
    """RGB colour (0..1, shape (n, 3)) of each z through `colormap` over `limits_nm`."""
    from napari.utils.colormaps import ensure_colormap

    low, high = limits_nm
    t = np.clip((np.asarray(z_nm, dtype=float) - low) / (high - low), 0.0, 1.0)
    return np.asarray(ensure_colormap(colormap).map(t), dtype=float)[:, :3]


def z_colour_render(
    locs: LocalizationTable, *, pixel_nm: float, blur_nm: float, colormap: str = Z_COLORMAP
) -> tuple[np.ndarray, tuple[float, float], tuple[float, float]]:
    """RGB render of a 3D table: each pixel has the mean colour of its localizations' z, scaled by its density.

    Returns
    -------
    image : ndarray of float32, shape (n_y, n_x, 3)
        Values 0..1.
    origin_nm : (y, x)
        Corner of pixel [0, 0] (nm).
    limits_nm : (low, high)
        z range of the colour scale (nm).
    """
    limits = z_limits_nm(locs)
    colours = z_colours(locs.z_nm, limits, colormap=colormap)
    density = render_histogram(locs, pixel_nm=pixel_nm, blur_nm=blur_nm)
    counts = density.image
    channels = [render_histogram(locs, pixel_nm=pixel_nm, blur_nm=blur_nm, weights=colours[:, c]).image
                for c in range(3)]
    filled = counts > 0
    high = float(np.percentile(counts[filled], BRIGHTNESS_PERCENTILE)) if filled.any() else 1.0
    brightness = np.clip(counts / max(high, 1e-12), 0.0, 1.0)
    image = np.zeros((*counts.shape, 3), dtype=np.float32)
    for c, channel in enumerate(channels):
        mean = np.divide(channel, counts, out=np.zeros_like(counts), where=filled)
        image[..., c] = np.clip(mean * brightness, 0.0, 1.0)
    return image, density.origin_nm, limits
