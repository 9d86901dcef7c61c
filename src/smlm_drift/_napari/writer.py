"""npe2 writers: a Points layer of localizations to ThunderSTORM CSV or Picasso HDF5, features kept."""

from __future__ import annotations

from typing import Any

import numpy as np

from smlm_drift._napari.layers import table_from_layer
from smlm_drift.io import write_localizations


def write_thunderstorm_points(path: str, data: np.ndarray, attributes: dict[str, Any]) -> list[str]:
    """Write a localizations Points layer as ThunderSTORM CSV."""
    write_localizations(table_from_layer(data, attributes), path, format="thunderstorm")
    return [path]


def write_picasso_points(path: str, data: np.ndarray, attributes: dict[str, Any]) -> list[str]:
    """Write a localizations Points layer as Picasso HDF5 + YAML."""
    write_localizations(table_from_layer(data, attributes), path, format="picasso")
    return [path]
