"""Multiscale (pyramid) data of large renders, so napari shows every localization at every zoom.

napari draws a single-scale image with one texel per screen pixel picked from the many under it (nearest
sampling, no averaging): a render thousands of pixels wide, shown whole on a canvas about a thousand wide,
showed each sparse spot (a bead, a single molecule) by one of its pixels at best, dim or missing, different
ones at each zoom.  Given a list of levels each 2x smaller (``multiscale=True``), napari shows the coarsest
level that still has a texel per screen pixel of the current view, and every count is in it.

Plain numpy; no napari or Qt import.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PYRAMID_ABOVE_SIDE_PX", "PYRAMID_TOP_SIDE_PX", "sum_pyramid"]

#: Renders with a side longer than this (px) open as a pyramid.  napari shows level k once the view spans more
#: than 2^k canvases (grid cells) of data pixels.  Measured with 100 isolated spots (a single localization each,
#: the render's 1 px blur) at fit-to-view in napari's default window (canvas about 1100 x 950 px): single-scale,
#: every spot shows bright up to 2048 px, 86% at 4096 px, 45% at 6144 px (a third not at all); in the before /
#: after side by side (cells half as wide) 93% at 2048 px and half at 3072 px.  With the pyramid, 93 to 100%
#: in every case.  Up to 1024 px a render is shown at level 0 anyway.
PYRAMID_ABOVE_SIDE_PX = 1024
#: The pyramid goes down until its coarsest level is at most this many pixels a side: half a canvas, so the
#: coarsest level also fits a cell of the side-by-side grid (napari's 3D view shows the coarsest level).
PYRAMID_TOP_SIDE_PX = 512


def sum_pyramid(image: np.ndarray, *, top_side_px: int = PYRAMID_TOP_SIDE_PX) -> list[np.ndarray]:
    """Levels of 2 x 2 block sums, from `image` down to a level of at most `top_side_px` pixels a side.

    Parameters
    ----------
    image : ndarray of shape (n_y, n_x) or (n_y, n_x, n_channels)
        Level 0: counts per pixel (or per pixel and channel), pixel size ``p`` nm.
    top_side_px : int
        The coarsest level's longest side is at most this (px), >= 1.

    Returns
    -------
    list of ndarray
        Level 0 is `image` itself (the same object); level k has shape
        ``(ceil(n_y / 2^k), ceil(n_x / 2^k)[, n_channels])``, pixel size ``2^k p`` nm, and each of its pixels
        is the sum of the 2^k x 2^k pixels of level 0 under it.  An odd side is padded with a zero row or
        column first, so every level sums to the sum of level 0 (to float rounding; the dtype of `image` is
        kept, float64 for integers).  A single level when `image` already fits `top_side_px`.

    Raises
    ------
    ValueError
        If `image` is not 2D or 3D, or `top_side_px` < 1.
    """
    if image.ndim not in (2, 3):
        raise ValueError(f"image must have shape (n_y, n_x) or (n_y, n_x, n_channels), got {image.shape}")
    if top_side_px < 1:
        raise ValueError(f"top_side_px must be >= 1, got {top_side_px}")
    levels = [image]
    while max(levels[-1].shape[:2]) > top_side_px:
        level = levels[-1]
        if not np.issubdtype(level.dtype, np.floating):
            level = level.astype(np.float64)
        ny, nx = level.shape[:2]
        pad = [(0, ny % 2), (0, nx % 2)] + [(0, 0)] * (level.ndim - 2)
        level = np.pad(level, pad)
        blocks = level.reshape(level.shape[0] // 2, 2, level.shape[1] // 2, 2, *level.shape[2:])
        levels.append(blocks.sum(axis=(1, 3), dtype=level.dtype))
    return levels
