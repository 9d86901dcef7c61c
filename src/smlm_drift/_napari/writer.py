"""npe2 writers: a Points layer of localizations to ThunderSTORM CSV or Picasso HDF5, features kept; or the
table behind a render (Image) layer of this plugin, the only layer a file of more than ``POINTS_LIMIT``
localizations (and its correction) opens as."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from smlm_drift._napari.layers import TABLE_KEY, table_from_layer
from smlm_drift.io import write_localizations
from smlm_drift.table import LocalizationTable

#: Layer metadata a user (or a script) may set to give a table without one its camera pixel size (nm).
PIXEL_SIZE_KEY = "pixel_size_nm"


class LayerWriteError(RuntimeError):
    """A layer this plugin's writer cannot write; the message says why and what to do.  Not a ValueError:
    napari takes a ValueError from a writer for "not a valid writer" and shows only that, dropping the
    message."""


def _layer_table(data: Any, attributes: dict[str, Any]) -> LocalizationTable:
    """The table a Points layer holds (:func:`~smlm_drift._napari.layers.table_from_layer`), or the one a render
    carries: napari gives a writer an Image layer's pixels as `data` (no ``features`` among its attributes)."""
    if "features" in attributes:
        return table_from_layer(data, attributes)
    table = (attributes.get("metadata") or {}).get(TABLE_KEY)
    if not isinstance(table, LocalizationTable):
        raise ValueError(f"the image layer {attributes.get('name', '')!r} is not a render of localizations: only "
                         "the renders this plugin makes carry their localization table; choose another format "
                         "(TIFF) for an image")
    return table


def _shown(write):
    """The writer with its ValueErrors (bad layer, bad path, missing pixel size) raised as LayerWriteError,
    so that napari shows their message."""

    @functools.wraps(write)
    def wrapped(path: str, data: np.ndarray, attributes: dict[str, Any]) -> list[str]:
        try:
            return write(path, data, attributes)
        except ValueError as exc:
            raise LayerWriteError(str(exc)) from exc

    return wrapped


@_shown
def write_thunderstorm_points(path: str, data: np.ndarray, attributes: dict[str, Any]) -> list[str]:
    """Write a localizations Points layer (or the table behind a render) as ThunderSTORM CSV."""
    write_localizations(_layer_table(data, attributes), path, format="thunderstorm")
    return [path]


@_shown
def write_picasso_points(path: str, data: np.ndarray, attributes: dict[str, Any]) -> list[str]:
    """Write a localizations Points layer (or the table behind a render) as Picasso HDF5 + YAML.

    Picasso stores camera pixels: a table without a pixel size takes ``metadata["pixel_size_nm"]`` of the layer;
    without either, the error says where to give one.
    """
    locs = _layer_table(data, attributes)
    pixel = (attributes.get("metadata") or {}).get(PIXEL_SIZE_KEY)
    if locs.pixel_size_nm is None and pixel is None:
        raise ValueError(
            f"cannot write {path!r} as Picasso HDF5: this table has no camera pixel size (Picasso files store "
            "positions in camera pixels). Use the Drift correction widget's 'Save corrected…' (it asks for the "
            "pixel size), save as ThunderSTORM CSV, or set layer.metadata['pixel_size_nm']"
        )
    write_localizations(locs, path, format="picasso", pixel_size_nm=pixel)
    return [path]
