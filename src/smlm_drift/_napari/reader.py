"""npe2 reader: a localization file opens as a render (Image) and, when not huge, a Points layer."""

from __future__ import annotations

import os
from collections.abc import Callable

from smlm_drift._napari.layers import LayerDataTuple, table_layer_data
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift.drift import read_drift_csv
from smlm_drift.io import LocalizationFileError, detect_format, read_localizations


#: Extensions only localization files have here: a broken file of these is reported, not refused.
BROKEN_IS_OURS = (".hdf5", ".h5", ".smlm", ".mat")
#: Text extensions: an empty file of these is reported (it cannot be anyone's table).
TEXT_EXTENSIONS = (".csv", ".txt", ".tsv", ".dat")


def get_reader(path: str | list[str]) -> Callable[[str | list[str]], list[LayerDataTuple]] | None:
    """Return a reader when `path` is a localization file this plugin understands."""
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    for p in paths:
        if not os.path.isfile(p):
            return None
        try:
            detect_format(p)
        except LocalizationFileError:
            # a file of the right extension that is broken, or empty: still ours, so the user gets our error
            # (a CSV that is not a localization table is left to other readers: it may be theirs)
            ext = os.path.splitext(p)[1].lower()
            if ext not in BROKEN_IS_OURS and not (ext in TEXT_EXTENSIONS and os.path.getsize(p) == 0):
                return None
        except OSError:
            return None
    return read_layers


def read_layers(path: str | list[str]) -> list[LayerDataTuple]:
    """Read each file into layer-data tuples (raises our clear error for a broken file)."""
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    layers: list[LayerDataTuple] = []
    for p in paths:
        locs = read_localizations(p)
        stem = os.path.splitext(os.path.basename(p))[0]
        truth = _companion_truth(p, locs.frame_origin)
        layers.extend(table_layer_data(locs, name=stem, metadata={TRUTH_KEY: truth} if truth is not None else None))
    return layers


def _companion_truth(path: str, frame_origin: int):
    """The true drift written by ``smlm-drift simulate`` beside ``PREFIX_locs.csv`` (``PREFIX_drift.csv``)."""
    base, ext = os.path.splitext(path)
    if not base.endswith("_locs"):
        return None
    candidate = base[: -len("_locs")] + "_drift.csv"
    if not os.path.isfile(candidate):
        return None
    try:
        return read_drift_csv(candidate, frame_origin=frame_origin)
    except (ValueError, OSError):
        return None
