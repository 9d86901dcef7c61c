"""Turn tables and renders into napari layer-data tuples, and layers back into tables.

Plain data only (numpy, pandas, dicts): no napari or Qt import at module level, so every adapter is
testable without a viewer.  Layer coordinates are nm in napari's order: (y, x) for 2D tables, (z, y, x) for
tables with z (so napari's 3D view shows them in depth); ``units`` are nm on every axis, and the axes are
labelled ``z``, ``y``, ``x`` (napari's slider of a 3D table's z then says it is z, not frames).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from smlm_drift._napari.pyramid import PYRAMID_ABOVE_SIDE_PX, sum_pyramid
from smlm_drift._napari.zcolour import Z_COLORMAP, z_colour_render, z_limits_nm
from smlm_drift.estimators.common.defaults import (
    default_render_pixel_nm as default_pixel,
)
from smlm_drift.render import render_histogram
from smlm_drift.table import LocalizationTable

__all__ = [
    "TABLE_KEY",
    "DATASET_KEY",
    "POINTS_LIMIT",
    "POINTS_SHOWN_LIMIT",
    "HIDDEN_POINTS_KEY",
    "points_layer_data",
    "render_layer_data",
    "table_from_layer",
    "table_layer_data",
    "default_render_pixel_nm",
    "AXIS_LABELS_2D",
    "AXIS_LABELS_3D",
    "render_contrast_limits",
    "render_levels",
    "level_zero",
    "SPARSE_SIGNAL_FRACTION",
]

#: Layer metadata key under which the full LocalizationTable travels with a layer.
TABLE_KEY = "smlm_drift_table"
#: Layer metadata key of the data set a layer shows (the file stem): the Points and the render of one table
#: share it, so pickers list the data set once and outputs are named after it ("cell3 corrected").
DATASET_KEY = "smlm_drift_dataset"
#: Tables larger than this open as a rendered Image only: Points of millions of
#: localizations make the viewer unresponsive under software OpenGL.
POINTS_LIMIT = 200_000
#: Points layers of a 2D table of more localizations than this open hidden (and the before / after views show
#: them only if the user did): at the default point size they cover the render as one solid patch (100 k
#: localizations of the thesis preset over 20 um); the render shows the data, the Points are there to
#: inspect (tick their eye).  Those of a 3D table stay shown: they are what napari's 3D view draws.
POINTS_SHOWN_LIMIT = 20_000
#: Layer metadata key marking such a Points layer.
HIDDEN_POINTS_KEY = "smlm_drift_points_hidden_by_default"

LayerDataTuple = tuple[Any, dict[str, Any], str]
#: Colour of the Points of a 2D table (3D tables are coloured by z).
POINTS_COLOUR = "#ffcc33"


#: The display render: about one localization precision per pixel, 2 to 50 nm, at most this many pixels a side.
DISPLAY_RENDER_MAX_SIDE_PX = 4096


def default_render_pixel_nm(locs: LocalizationTable, *, max_side: int = DISPLAY_RENDER_MAX_SIDE_PX) -> float:
    """Display render pixel (nm): about the median precision (10 nm without one), 2 to 50 nm, capped so
    the image stays <= `max_side` px (:func:`smlm_drift.estimators.common.defaults.default_render_pixel_nm`)."""
    return default_pixel(locs, sigmas=1.0, max_side_px=max_side, min_nm=2.0, max_nm=50.0)


#: A render whose signal (pixels above 1% of its peak) covers less than this fraction of its pixels is sparse:
#: beads or fiducials in a large field (the bundled bead sample: 0.01%; the thesis and DNA-PAINT presets and
#: the tests' small simulations: 9 to 37%).
SPARSE_SIGNAL_FRACTION = 0.01


def _is_sparse(image: np.ndarray) -> bool:
    """Whether a render's signal (pixels above 1% of its peak) covers less than ``SPARSE_SIGNAL_FRACTION``."""
    peak = float(image.max()) if image.size else 0.0
    return peak > 0 and np.count_nonzero(image > 0.01 * peak) < SPARSE_SIGNAL_FRACTION * image.size


def render_contrast_limits(image: np.ndarray) -> tuple[float, float]:
    """Contrast limits of a histogram render: 0 to the 99.5th percentile of its non-zero pixels, or for a sparse
    render (``SPARSE_SIGNAL_FRACTION``) to the median of its signal pixels.

    A sparse render's spots are a few pixels of a field thousands wide: at full resolution most of a spot's
    pixels are in its tail, so limits set by the peaks showed the bead sample nearly black; up to the median,
    every spot shows bright and whole (its peak saturated)."""
    positive = image[image > 0]
    if positive.size == 0:
        return (0.0, 1.0)
    if _is_sparse(image):
        high = float(np.median(positive[positive > 0.01 * float(positive.max())]))
    else:
        high = float(np.percentile(positive, 99.5))
    return (0.0, max(high, 1e-6))


def render_levels(image: np.ndarray, *, rgb: bool) -> np.ndarray | list[np.ndarray]:
    """What a render's Image layer holds: `image` itself when no side exceeds ``PYRAMID_ABOVE_SIDE_PX``,
    else a pyramid of it (open it with ``multiscale=True``) that one pair of contrast limits suits at every
    level: block sums (:func:`~smlm_drift._napari.pyramid.sum_pyramid`) for a sparse render (each spread
    over 3 x 3 texels), block means for a dense one.

    Parameters
    ----------
    image : ndarray of float32, shape (n_y, n_x), or (n_y, n_x, 3) when `rgb`
        Level 0: a histogram render (counts per pixel), or an RGB render (values 0..1).
    rgb : bool
        Whether `image` is RGB (its sparseness is that of its brightest channel per pixel).

    Returns
    -------
    ndarray, or list of ndarray of float32
        `image`, or its levels, level 0 `image` itself (the counts: what anything reading the layer's data
        back reads, :func:`level_zero`), level k ``2^k`` times smaller a side.

    Notes
    -----
    napari shows every level with the layer's one pair of contrast limits (:func:`render_contrast_limits` of
    level 0).  Block means keep the units of level 0 (counts per level-0 pixel, as GPU mipmaps average):
    what a dense render (DNA-PAINT, microtubules) needs; its block sums are 4^k times brighter at level k
    (its limits 14 times, at level 2 of the DNA-PAINT sample), a saturated overview.  A spot smaller than a
    block (a bead, a single molecule in a sparse render) keeps its whole count in one to four texels of a
    block sum, never less than its peak at level 0, but is spread over the block by a mean: by means, only
    55 of 100 isolated molecules of a 6144 px render showed bright at fit to view, by sums 95.  napari picks
    the coarsest level with at least one texel per screen pixel, so it still shows a level shrunk up to 2
    times, by one texel in up to 2 x 2 (nearest): a sparse level's texels take the largest of the 3 x 3
    around them (a spot one texel wide drawn three wide, also at the image's edge), or 12 of 100 molecules of
    one pixel each went missing at the overview.  An RGB level is scaled down where a channel of a block sum
    exceeds 1 (hue kept).
    """
    if max(image.shape[:2]) <= PYRAMID_ABOVE_SIDE_PX:
        return image
    levels = sum_pyramid(image)
    if not _is_sparse(image.max(axis=-1) if rgb else image):
        return [image] + [level / np.float32(4**k) for k, level in enumerate(levels) if k]
    from scipy import ndimage

    shown = [image]
    for level in levels[1:]:
        if rgb:
            level = level / np.maximum(level.max(axis=-1, keepdims=True), np.float32(1.0))
        shown.append(ndimage.maximum_filter(level, size=(3, 3) + (1,) * (level.ndim - 2), mode="constant"))
    return shown


def level_zero(data: Any) -> np.ndarray:
    """The full-resolution image of an Image layer's data (or of :func:`render_layer_data`'s): level 0 of a
    multiscale one (a sequence of levels: ``np.asarray`` of napari's gives the coarsest), the array itself
    otherwise."""
    if isinstance(data, Sequence):
        return np.asarray(data[0])
    return np.asarray(data)


#: Labels of the layers' axes, napari's order (the dims slider of a 3D table's z shows "z").
AXIS_LABELS_3D = ("z", "y", "x")
AXIS_LABELS_2D = AXIS_LABELS_3D[1:]


def _units(locs: LocalizationTable) -> tuple[str, ...]:
    return ("nm",) * (3 if locs.has_z else 2)


def _axis_labels(locs: LocalizationTable) -> tuple[str, ...]:
    return AXIS_LABELS_3D if locs.has_z else AXIS_LABELS_2D


def points_layer_data(locs: LocalizationTable, *, name: str = "localizations") -> LayerDataTuple:
    """Points layer: one point per localization at (y, x) nm, or (z, y, x) nm when the table has z (then
    coloured by z), every column as a feature; a 2D table's hidden above ``POINTS_SHOWN_LIMIT`` localizations."""
    columns = [locs.z_nm, locs.y_nm, locs.x_nm] if locs.has_z else [locs.y_nm, locs.x_nm]
    data = np.column_stack(columns)
    features = locs.to_dataframe()
    size = 2.0 * float(np.median(locs.uncertainty_nm)) if locs.uncertainty_nm is not None else 20.0
    kwargs: dict[str, Any] = {
        "name": name,
        "features": features,
        "size": max(size, 5.0),
        "units": _units(locs),
        "axis_labels": _axis_labels(locs),
        "face_color": POINTS_COLOUR,
        # the border in the face colour: napari draws points smaller than a screen pixel mostly as their
        # anti-aliased border, which would otherwise make an overview grey
        "border_color": POINTS_COLOUR,
        "border_width": 0,
        "metadata": {TABLE_KEY: locs},
    }
    if len(locs) > POINTS_SHOWN_LIMIT and not locs.has_z:  # 3D: the Points are what napari's 3D view shows
        kwargs["visible"] = False
        kwargs["metadata"][HIDDEN_POINTS_KEY] = True
    if locs.has_z and len(locs):
        limits = z_limits_nm(locs)
        kwargs.update(face_color="z_nm", face_colormap=Z_COLORMAP, face_contrast_limits=limits,
                      border_color="z_nm", border_colormap=Z_COLORMAP, border_contrast_limits=limits)
    return (data, kwargs, "points")


def render_layer_data(
    locs: LocalizationTable,
    *,
    name: str = "render",
    pixel_nm: float | None = None,
    blur_nm: float | None = None,
    colormap: str = "magma",
) -> LayerDataTuple:
    """Image layer placed in nm with ``scale``/``translate``: a 2D histogram render (`colormap`), or for a
    table with z an RGB render coloured by z (:mod:`smlm_drift._napari.zcolour`); multiscale when it is
    large (:func:`render_levels`: napari then shows every localization at every zoom)."""
    pixel_nm = default_render_pixel_nm(locs) if pixel_nm is None else pixel_nm
    blur_nm = pixel_nm if blur_nm is None else blur_nm
    metadata: dict[str, Any] = {TABLE_KEY: locs, "pixel_nm": pixel_nm}
    kwargs: dict[str, Any] = {
        "name": name,
        "scale": (pixel_nm, pixel_nm),
        "units": ("nm", "nm"),
        "axis_labels": AXIS_LABELS_2D,
        "blending": "additive",
        "metadata": metadata,
    }
    if locs.has_z:
        image, origin, limits = z_colour_render(locs, pixel_nm=pixel_nm, blur_nm=blur_nm)
        metadata["z_colour_limits_nm"] = limits
        kwargs.update(rgb=True, contrast_limits=(0.0, 1.0))
    else:
        render = render_histogram(locs, pixel_nm=pixel_nm, blur_nm=blur_nm)
        image, origin = render.image.astype(np.float32), render.origin_nm
        kwargs.update(colormap=colormap, contrast_limits=render_contrast_limits(image))
    kwargs["translate"] = origin
    data = render_levels(image, rgb=locs.has_z)
    kwargs["multiscale"] = isinstance(data, list)
    return (data, kwargs, "image")


def table_layer_data(
    locs: LocalizationTable, *, name: str, metadata: dict[str, Any] | None = None
) -> list[LayerDataTuple]:
    """How a table is shown: its render (``"<name> render"``, always) and, up to ``POINTS_LIMIT``
    localizations, a Points layer `name`; both carry ``DATASET_KEY = name`` and `metadata`."""
    layers = [render_layer_data(locs, name=f"{name} render")]
    if len(locs) <= POINTS_LIMIT:
        layers.append(points_layer_data(locs, name=name))
    for _, kwargs, _ in layers:
        kwargs["metadata"].update({DATASET_KEY: name, **(metadata or {})})
    return layers


def _positions(data: np.ndarray, has_z: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """x, y (and z when the layer has a third axis and the table z) from Points data in napari order."""
    data = np.asarray(data, dtype=float)
    z = data[:, -3] if has_z and data.shape[1] >= 3 else None
    return data[:, -1], data[:, -2], z


def table_from_layer(data: np.ndarray | None, attributes: dict[str, Any]) -> LocalizationTable:
    """The LocalizationTable behind a layer.

    Layers made by this plugin carry their table in metadata; if the user
    moved points, the positions come from the layer data.  Other Points layers
    are rebuilt from their ``features`` (``frame`` needed) and coordinates
    ((y, x), or (z, y, x)).
    """
    metadata = attributes.get("metadata") or {}
    table = metadata.get(TABLE_KEY)
    if isinstance(table, LocalizationTable):
        if data is not None and len(data) == len(table) and np.ndim(data) == 2 and np.shape(data)[1] >= 2:
            x, y, z = _positions(data, table.has_z)
            moved = not (np.allclose(x, table.x_nm) and np.allclose(y, table.y_nm))
            if z is not None:
                moved = moved or not np.allclose(z, table.z_nm)
            return table.with_positions(x_nm=x, y_nm=y, z_nm=z) if moved else table
        if data is None or np.ndim(data) != 2 or len(data) == len(table):
            return table
        raise ValueError(
            f"the layer has {len(data)} points but its localization table {len(table)}; points were added or "
            "deleted in the viewer, so the table no longer matches - reopen the file"
        )
    features = attributes.get("features")
    if features is None or "frame" not in getattr(features, "columns", []):
        raise ValueError(
            "this Points layer has no 'frame' feature, so it is not a localization table; open the file with "
            "the napari-smlm-drift reader or add a 'frame' feature"
        )
    features = pd.DataFrame(features)
    data = np.asarray(data, dtype=float)
    x, y, z = _positions(data, True)
    if z is None and "z_nm" in features:
        z = features["z_nm"].to_numpy()
    extra = {c: features[c].to_numpy() for c in features.columns if c not in ("frame", "x_nm", "y_nm", "z_nm", "uncertainty_nm")}
    return LocalizationTable.from_arrays(
        frame=features["frame"].to_numpy(),
        x_nm=x,
        y_nm=y,
        z_nm=z,
        uncertainty_nm=features["uncertainty_nm"].to_numpy() if "uncertainty_nm" in features else None,
        extra=extra,
    )
