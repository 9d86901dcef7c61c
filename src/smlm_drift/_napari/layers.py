"""Turn tables, renders and drift results into napari layer-data tuples, and back.

Plain data only (numpy, pandas, dicts): no napari or Qt import, so every
adapter is testable without a viewer.  Layer coordinates are nm, in napari's
(row, column) = (y, x) order, with ``units = ("nm", "nm")``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from smlm_drift.extent import robust_extent_nm
from smlm_drift.render import render_histogram
from smlm_drift.table import LocalizationTable

__all__ = [
    "TABLE_KEY",
    "POINTS_LIMIT",
    "points_layer_data",
    "render_layer_data",
    "table_from_layer",
    "table_layer_data",
    "default_render_pixel_nm",
]

#: Layer metadata key under which the full LocalizationTable travels with a layer.
TABLE_KEY = "smlm_drift_table"
#: Tables larger than this open as a rendered Image only: Points of millions of
#: localizations make the viewer unresponsive under software OpenGL.
POINTS_LIMIT = 200_000

LayerDataTuple = tuple[Any, dict[str, Any], str]


def default_render_pixel_nm(locs: LocalizationTable, *, max_side: int = 4096) -> float:
    """Render pixel: about the median uncertainty (or 10 nm), capped so the image stays <= `max_side` px.

    The field is the robust extent: a far outlier does not coarsen the render.
    """
    base = float(np.median(locs.uncertainty_nm)) if locs.uncertainty_nm is not None else 10.0
    base = min(max(base, 2.0), 50.0)
    extent = float(max(np.max(robust_extent_nm(locs.positions_nm(("x", "y"))).size_nm), 1.0))
    return max(base, extent / max_side)


def points_layer_data(locs: LocalizationTable, *, name: str = "localizations") -> LayerDataTuple:
    """Points layer: one point per localization at (y, x) nm, every column as a feature."""
    data = np.column_stack([locs.y_nm, locs.x_nm])
    features = locs.to_dataframe()
    size = 2.0 * float(np.median(locs.uncertainty_nm)) if locs.uncertainty_nm is not None else 20.0
    kwargs = {
        "name": name,
        "features": features,
        "size": max(size, 5.0),
        "units": ("nm", "nm"),
        "face_color": "#ffcc33",
        "border_width": 0,
        "metadata": {TABLE_KEY: locs},
    }
    return (data, kwargs, "points")


def render_layer_data(
    locs: LocalizationTable,
    *,
    name: str = "render",
    pixel_nm: float | None = None,
    blur_nm: float | None = None,
    colormap: str = "magma",
) -> LayerDataTuple:
    """Image layer: 2D histogram render placed in nm with ``scale``/``translate``."""
    pixel_nm = default_render_pixel_nm(locs) if pixel_nm is None else pixel_nm
    blur_nm = pixel_nm if blur_nm is None else blur_nm
    render = render_histogram(locs, pixel_nm=pixel_nm, blur_nm=blur_nm)
    image = render.image.astype(np.float32)
    high = float(np.percentile(image[image > 0], 99.5)) if np.any(image > 0) else 1.0
    kwargs = {
        "name": name,
        "scale": (pixel_nm, pixel_nm),
        "translate": render.origin_nm,
        "units": ("nm", "nm"),
        "colormap": colormap,
        "contrast_limits": (0.0, max(high, 1e-6)),
        "blending": "additive",
        "metadata": {TABLE_KEY: locs, "pixel_nm": pixel_nm},
    }
    return (image, kwargs, "image")


def table_layer_data(
    locs: LocalizationTable, *, name: str, metadata: dict[str, Any] | None = None
) -> list[LayerDataTuple]:
    """How a table is shown: its render (``"<name> render"``, always) and, up to ``POINTS_LIMIT``
    localizations, a Points layer `name`; `metadata` is added to both."""
    layers = [render_layer_data(locs, name=f"{name} render")]
    if len(locs) <= POINTS_LIMIT:
        layers.append(points_layer_data(locs, name=name))
    for _, kwargs, _ in layers:
        kwargs["metadata"].update(metadata or {})
    return layers


def table_from_layer(data: np.ndarray | None, attributes: dict[str, Any]) -> LocalizationTable:
    """The LocalizationTable behind a layer.

    Layers made by this plugin carry their table in metadata; if the user
    moved points, the positions come from the layer data.  Other Points layers
    are rebuilt from their ``features`` (``frame`` needed) and coordinates.
    """
    metadata = attributes.get("metadata") or {}
    table = metadata.get(TABLE_KEY)
    if isinstance(table, LocalizationTable):
        if data is not None and len(data) == len(table) and np.ndim(data) == 2 and np.shape(data)[1] >= 2:
            y = np.asarray(data)[:, -2]
            x = np.asarray(data)[:, -1]
            if not (np.allclose(x, table.x_nm) and np.allclose(y, table.y_nm)):
                return table.with_positions(x_nm=x, y_nm=y, z_nm=table.z_nm)
            return table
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
    extra = {c: features[c].to_numpy() for c in features.columns if c not in ("frame", "x_nm", "y_nm", "z_nm", "uncertainty_nm")}
    return LocalizationTable.from_arrays(
        frame=features["frame"].to_numpy(),
        x_nm=data[:, -1],
        y_nm=data[:, -2],
        z_nm=features["z_nm"].to_numpy() if "z_nm" in features else None,
        uncertainty_nm=features["uncertainty_nm"].to_numpy() if "uncertainty_nm" in features else None,
        extra=extra,
    )
