"""File dialogs of the widgets: a suggested name next to the source file, the default suffix of the chosen
filter, the camera pixel size when a Picasso file needs one, and yes/no questions."""

from __future__ import annotations

import os
from pathlib import Path

from qtpy.QtWidgets import QFileDialog, QInputDialog, QMessageBox, QWidget

from smlm_drift.table import LocalizationTable

__all__ = ["suggested_path", "ask_save_path", "ask_open_path", "ask_pixel_size", "ask_yes_no",
           "LOCALIZATION_FILTERS", "DRIFT_FILTERS", "OPEN_FILTERS", "DEFAULT_PIXEL_SIZE_NM"]

#: Save filters, each with its default suffix; the one of the suggested name's extension is preselected.
LOCALIZATION_FILTERS = {"Picasso HDF5 (*.hdf5)": ".hdf5", "ThunderSTORM CSV (*.csv)": ".csv"}
DRIFT_FILTERS = {"Drift trace CSV (*.csv)": ".csv"}
#: Open filter: the file names of the plugin's reader (``napari.yaml``, readers: filename_patterns).
OPEN_FILTERS = {"Localization files (*.csv *.txt *.tsv *.hdf5 *.h5 *.mat *.smlm)": ""}
#: Starting value of the pixel-size question (a common EMCCD/sCMOS pixel behind a 100x objective).
DEFAULT_PIXEL_SIZE_NM = 100.0


def _package_folder() -> Path:
    import smlm_drift

    return Path(smlm_drift.__file__).resolve().parent


def suggested_path(locs: LocalizationTable, *, name: str, suffix: str) -> str:
    """``<source stem><suffix>`` next to the source file (``cell3_locs_undrift.hdf5``); in the home folder when
    the source is unknown, not writable or inside this package (the bundled samples)."""
    source = Path(locs.source_path) if locs.source_path else None
    stem = source.stem if source is not None else name.replace(" ", "_")
    folder = source.parent if source is not None else Path.home()
    inside_package = source is not None and _package_folder() in source.resolve().parents
    if inside_package or not os.access(folder, os.W_OK):
        folder = Path.home()
    return str(folder / f"{stem}{suffix}")


def _with_suffix(path: str, suffix: str, allowed: tuple[str, ...]) -> str:
    return path if Path(path).suffix.lower() in allowed else path + suffix


def ask_save_path(parent: QWidget | None, title: str, suggested: str, filters: dict[str, str]) -> str | None:
    """Save dialog starting at `suggested`; a name typed without a known extension gets the filter's suffix."""
    names = list(filters)
    initial = next((f for f in names if filters[f] == Path(suggested).suffix), names[0])
    path, chosen = QFileDialog.getSaveFileName(parent, title, suggested, ";;".join(names), initial)
    if not path:
        return None
    allowed = tuple(set(filters.values()) | {".h5"})
    return _with_suffix(path, filters.get(chosen, filters[initial]), allowed)


def ask_open_path(parent: QWidget | None, title: str, folder: str, filters: dict[str, str]) -> str | None:
    path, _ = QFileDialog.getOpenFileName(parent, title, folder, ";;".join([*filters, "All files (*)"]))
    return path or None


def ask_pixel_size(parent: QWidget | None, *, target: str) -> float | None:
    """Ask for the camera pixel size (nm) a Picasso file stores its positions in; None when cancelled."""
    value, ok = QInputDialog.getDouble(
        parent, "Camera pixel size",
        f"Picasso files store positions in camera pixels, and this table has no pixel size.\n"
        f"Pixel size of the camera (nm) for {Path(target).name}:",
        DEFAULT_PIXEL_SIZE_NM, 1.0, 100_000.0, 2)
    return float(value) if ok else None


def ask_yes_no(parent: QWidget | None, title: str, question: str) -> bool:
    """Ask `question` with Yes (the default) and No; True for Yes."""
    yes, no = QMessageBox.StandardButton.Yes, QMessageBox.StandardButton.No
    return QMessageBox.question(parent, title, question, yes | no, yes) == yes
