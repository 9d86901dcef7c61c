"""Data sets in a viewer: the table behind a Points layer and its render, listed once, and the layers the
widgets make from them (update in place, remove when they no longer apply).

napari's model only (``napari.layers``, a ``ViewerModel`` or ``Viewer``); no Qt.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from smlm_drift._napari.layers import DATASET_KEY, TABLE_KEY, LayerDataTuple, table_from_layer
from smlm_drift.table import LocalizationTable

__all__ = [
    "OWNER_KEY",
    "Dataset",
    "find_datasets",
    "dataset_of_layer",
    "layer_table",
    "is_points",
    "update_or_add",
    "owned_layers",
    "remove_owned",
    "project_all_z",
    "project_added_tables",
    "PROJECT_ADDED_REF",
]

#: Metadata of layers a widget made from a data set: the data set's name (they are updated in place, and
#: are not data sets of their own: correcting a corrected table is not offered).
OWNER_KEY = "smlm_drift_result_of"


def is_points(layer: Any) -> bool:
    """Whether `layer` is a napari Points layer (by its public class)."""
    from napari.layers import Points

    return isinstance(layer, Points)


def layer_table(layer: Any) -> LocalizationTable:
    """The localization table behind a layer (positions from the layer's data when it is Points)."""
    data = layer.data if is_points(layer) else None
    return table_from_layer(data, {"metadata": layer.metadata, "features": getattr(layer, "features", None)})


@dataclass(frozen=True, eq=False)
class Dataset:
    """One localization table and the layers that show it (its Points first, then its renders).

    Attributes
    ----------
    name : str
        What pickers show and outputs are named after: the file stem (``"cell3"``), made unique in the viewer.
    layers : tuple of napari layers
        The layers of this table, Points first.
    """

    name: str
    layers: tuple[Any, ...]

    @property
    def primary(self) -> Any:
        """The layer the table is read from: its Points (positions the user may have moved), else its render."""
        return self.layers[0]

    def table(self) -> LocalizationTable:
        return layer_table(self.primary)

    @property
    def metadata(self) -> dict[str, Any]:
        return self.primary.metadata


def _dataset_key(layer: Any) -> Any | None:
    """What groups layers into one data set: the table object they carry, or the layer itself for a foreign
    Points layer with a ``frame`` feature; None for layers that are no data set (or were made by a widget)."""
    if OWNER_KEY in layer.metadata:
        return None
    table = layer.metadata.get(TABLE_KEY)
    if isinstance(table, LocalizationTable):
        return ("table", id(table))
    features = getattr(layer, "features", None)
    if is_points(layer) and features is not None and "frame" in features.columns:
        return ("layer", id(_unproxied(layer)))
    return None


def _base_name(layer: Any) -> str:
    name = layer.metadata.get(DATASET_KEY)
    if isinstance(name, str) and name:
        return name
    if not is_points(layer) and layer.name.endswith(" render"):
        return layer.name[: -len(" render")]
    return layer.name


def find_datasets(layers: Iterable[Any]) -> list[Dataset]:
    """The data sets among `layers`, in the order they first appear; names made unique (``"cell3 [2]"``)."""
    groups: dict[Any, list[Any]] = {}
    for layer in layers:
        key = _dataset_key(layer)
        if key is not None:
            groups.setdefault(key, []).append(layer)
    out: list[Dataset] = []
    used: set[str] = set()
    for members in groups.values():
        members.sort(key=lambda layer: not is_points(layer))
        name = base = _base_name(members[0])
        n = 1
        while name in used:
            n += 1
            name = f"{base} [{n}]"
        used.add(name)
        out.append(Dataset(name=name, layers=tuple(members)))
    return out


def _unproxied(layer: Any) -> Any:
    """The layer itself where `layer` is napari's proxy of it (a plugin widget's viewer hands out a new proxy
    object at every access, so proxies of one layer are not identical)."""
    return getattr(layer, "__wrapped__", layer)


def dataset_of_layer(layer: Any, datasets: Sequence[Dataset]) -> Dataset | None:
    """The data set `layer` belongs to (None if it is none of them); napari's proxies of layers count as the
    layers."""
    layer = _unproxied(layer)
    for dataset in datasets:
        if any(_unproxied(member) is layer for member in dataset.layers):
            return dataset
    return None


def owned_layers(viewer: Any, owner: str) -> list[Any]:
    """Layers a widget made from the data set named `owner`."""
    return [layer for layer in viewer.layers if layer.metadata.get(OWNER_KEY) == owner]


def update_or_add(viewer: Any, layer_data: LayerDataTuple, *, owner: str) -> Any:
    """Put a layer-data tuple into the viewer: update the layer of that name `owner` made before, in place
    (same layer object, so the user's display settings stay), or add it.  The layer is marked as `owner`'s."""
    data, kwargs, kind = layer_data
    kwargs = {**kwargs, "metadata": {**kwargs.get("metadata", {}), OWNER_KEY: owner}}
    name = kwargs["name"]
    existing = next((layer for layer in owned_layers(viewer, owner) if layer.name == name), None)
    if existing is not None and _same_kind(existing, kind, data, kwargs):
        existing.data = data
        if kind == "points":
            existing.features = kwargs["features"]
            for part in ("face", "border"):  # colours by a feature follow the new features
                if f"{part}_colormap" in kwargs:
                    setattr(existing, f"{part}_color", kwargs[f"{part}_color"])
                    setattr(existing, f"{part}_contrast_limits", kwargs[f"{part}_contrast_limits"])
        for attribute in ("scale", "translate", "contrast_limits"):
            if attribute in kwargs:
                setattr(existing, attribute, kwargs[attribute])
        existing.metadata.update(kwargs["metadata"])
        return existing
    if existing is not None:
        viewer.layers.remove(existing)
    return getattr(viewer, f"add_{kind}")(data, **kwargs)


def _same_kind(layer: Any, kind: str, data: Any, kwargs: dict[str, Any]) -> bool:
    """Whether `layer` can take the new data in place (same layer type, dimensionality, RGB-ness and
    multiscale-ness; a multiscale layer takes a pyramid of another number of levels, all replaced)."""
    import napari.layers

    cls = {"points": napari.layers.Points, "image": napari.layers.Image, "vectors": napari.layers.Vectors}.get(kind)
    if cls is None or not isinstance(layer, cls):
        return False
    if kind == "image" and bool(layer.rgb) != bool(kwargs.get("rgb", False)):
        return False
    if kind == "image" and bool(layer.multiscale) != bool(kwargs.get("multiscale", False)):
        return False  # napari cannot turn a layer multiscale or back (a render that grew or shrank past it)
    return kind != "points" or layer.ndim == data.shape[1]


def remove_owned(viewer: Any, owner: str, *, keep: Iterable[str] = ()) -> list[str]:
    """Remove the layers `owner`'s results made that are not named in `keep` (diagnostics of a previous
    method that no longer apply); returns the names removed."""
    keep = set(keep)
    stale = [layer for layer in owned_layers(viewer, owner) if layer.name not in keep]
    for layer in stale:
        viewer.layers.remove(layer)
    return [layer.name for layer in stale]


def project_all_z(viewer: Any, locs: LocalizationTable) -> bool:
    """In napari's 2D view, show the localizations of every z (a projection, as a render is) rather than a
    thin slice: widen the slice of the z axis to the table's z range on both sides of the slider, so it covers
    every z from wherever the z slider is dragged to (margins fitted around the slider's position at the time
    cut off part of the data once it moved).  Returns whether it changed anything."""
    import numpy as np

    if not locs.has_z or len(locs) == 0 or viewer.dims.ndim < 3:
        return False
    axis = viewer.dims.ndim - 3
    low, high = float(np.min(locs.z_nm)), float(np.max(locs.z_nm))
    # the slider stays within the layers' z range, which holds this table's: from either end of it, the
    # whole range on each side reaches the other end (1 nm more, for rounding)
    lowest, highest = (float(v) for v in viewer.dims.range[axis][:2])
    want = max(high, highest) - min(low, lowest) + 1.0
    left, right = list(viewer.dims.margin_left), list(viewer.dims.margin_right)
    if left[axis] >= want and right[axis] >= want:
        return False
    left[axis], right[axis] = max(left[axis], want), max(right[axis], want)
    viewer.dims.margin_left, viewer.dims.margin_right = tuple(left), tuple(right)
    return True


#: The reference under which :func:`project_added_tables` connects its handler to a viewer's layer insertions.
PROJECT_ADDED_REF = "smlm_drift_project_added_tables"


def project_added_tables(viewer: Any) -> bool:
    """From now on, show every z of each 3D table added to `viewer` in its 2D view (:func:`project_all_z` as
    its layer is inserted), as the widgets do for the tables they look at.  Returns whether it connected (False:
    `viewer` already does so).

    Notes
    -----
    The handler runs after napari's own (napari calls its core callbacks first), so the viewer's dims already
    include the inserted layer.  It holds `viewer` weakly: the viewer's layer list holds the handler.
    """
    import weakref

    inserted = viewer.layers.events.inserted
    if PROJECT_ADDED_REF in inserted.callback_refs:
        return False
    viewer_ref = weakref.ref(viewer)

    def project(event: Any) -> None:
        table, target = event.value.metadata.get(TABLE_KEY), viewer_ref()
        if target is not None and isinstance(table, LocalizationTable) and table.has_z:
            project_all_z(target, table)

    inserted.connect(project, ref=PROJECT_ADDED_REF)
    return True
