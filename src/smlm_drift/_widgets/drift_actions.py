"""The Drift correction widget's file actions: *Open file…* (as File > Open, offering to drop the rows without a
valid position), *Save corrected…* (``<stem>_undrift`` next to the source, in its format when it is a writable
one, the camera pixel size asked for when a Picasso file needs it; never over the source), *Save drift trace…*
and *Apply drift from file…* (estimate on one channel, correct the others)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from magicgui.widgets import Container, PushButton

from smlm_drift._napari.correction import Correction, correction_from_drift
from smlm_drift._napari.reader import (
    OPEN_FILE_BUTTON,
    drop_invalid_question,
    missing_frames_question,
    needs_pixel_size,
    read_layers,
)
from smlm_drift._napari.layers import TABLE_KEY
from smlm_drift._napari.results import TRUTH_KEY, unmeasured_axes
from smlm_drift._widgets.file_dialogs import (
    DRIFT_FILTERS,
    LOCALIZATION_FILTERS,
    OPEN_FILTERS,
    ask_open_path,
    ask_pixel_size,
    ask_save_path,
    ask_yes_no,
    suggested_path,
)
from smlm_drift.drift import read_drift_csv
from smlm_drift.errors import InvalidRowsError, LocalizationFileError, MissingFramesError, OverwriteError
from smlm_drift.io import WRITE_FORMATS, output_format, write_localizations
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:
    from smlm_drift._widgets.drift_widget import DriftCorrectionWidget

__all__ = ["DriftFileActions", "corrected_suffix", "overwrite_refusal"]

OPEN_TIP = ("Open a localization file as File > Open does; when some rows have no valid position or frame, "
            "offers to open the others")
SAVE_TIP = "Write the corrected localizations (Picasso HDF5 or ThunderSTORM CSV)"
SAVE_TRACE_TIP = "Write the drift per frame (CSV), to apply to other channels"
#: The format a corrected table is saved in when its source's is not one the writers have.
DEFAULT_SAVE_FORMAT = "picasso"


def corrected_suffix(locs: LocalizationTable) -> str:
    """``_undrift`` and the extension of the source's own format when it is writable (ThunderSTORM CSV ->
    ``.csv``, Picasso -> ``.hdf5``), else of Picasso HDF5 (the other readers' formats have no writer) where the
    table knows its camera pixel size (which Picasso's pixels need), else of ThunderSTORM CSV (nm: a simulation,
    a table in nm, which Picasso would first ask a pixel size for)."""
    fallback = DEFAULT_SAVE_FORMAT if locs.pixel_size_nm else "thunderstorm"
    extensions = WRITE_FORMATS.get(locs.source_format, WRITE_FORMATS[fallback])
    return f"_undrift{extensions[0]}"


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def overwrite_refusal(path: str, source: str | None) -> str:
    """Why a save to `path` was refused (it would replace `source`, the file the localizations were read from,
    or the companion YAML of a Picasso source) and what to do, in the widget's words."""
    name = Path(path).name
    if source is None or _same_file(path, source):
        return f"Can't overwrite {name}: the localizations were read from it; choose another name."
    return (f"Can't save as {name}: it would overwrite {Path(path).with_suffix('.yaml').name}, which the "
            "localizations were read with; choose another name.")


def _read_dropping(path: str, asked: InvalidRowsError, pixel_size_nm: float | None = None) -> list:
    """The layers of `path` without its invalid rows, once the user agreed to drop the rows `asked` about:
    the reader's "dropped N of M" warning of those rows is not passed on (the status says it, once); any
    other warning of the read is."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        layers = read_layers(path, drop_invalid=True, pixel_size_nm=pixel_size_nm)
    agreed = f"dropped {asked.count:,} of {asked.total:,} localizations"
    for w in caught:
        if agreed not in str(w.message):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return layers


class DriftFileActions:
    """Buttons and actions; `widget` is the Drift correction widget they act for."""

    def __init__(self, widget: DriftCorrectionWidget) -> None:
        self.widget = widget
        self._save_notes = {"unmeasured": "", "frc": ""}  # why saving deserves a second look, for its tooltip
        self.open_button = PushButton(text=OPEN_FILE_BUTTON, tooltip=OPEN_TIP)
        self.save_button = PushButton(text="Save corrected…", enabled=False, tooltip=SAVE_TIP)
        self.save_trace_button = PushButton(text="Save drift trace…", enabled=False, tooltip=SAVE_TRACE_TIP)
        self.apply_button = PushButton(text="Apply drift from file…",
                                       tooltip="Correct the chosen data set with a drift trace saved before "
                                               "(e.g. estimated on another channel)")
        self.buttons = Container(widgets=[self.save_button, self.save_trace_button, self.apply_button],
                                 layout="vertical", labels=False)
        self.open_button.changed.connect(self.open_file_dialog)
        self.save_button.changed.connect(self.save_corrected_dialog)
        self.save_trace_button.changed.connect(self.save_trace_dialog)
        self.apply_button.changed.connect(self.apply_drift_dialog)

    @property
    def correction(self) -> Correction | None:
        return self.widget.correction

    def set_running(self, running: bool) -> None:
        self.apply_button.enabled = not running
        measured = self.correction is not None and not set(unmeasured_axes(self.correction.result)) & {"x", "y"}
        self.save_button.enabled = self.save_trace_button.enabled = measured and not running

    def result_ready(self, correction: Correction | None) -> None:
        """A new correction (None: none, for the data set chosen): saving is offered only when its lateral
        drift was measured."""
        lost = sorted(set(unmeasured_axes(correction.result)) & {"x", "y"}) if correction is not None else []
        self.save_button.enabled = self.save_trace_button.enabled = correction is not None and not lost
        why = f"Not offered: the {' and '.join(lost)} drift was not measured. " if lost else ""
        self._save_notes = {"unmeasured": why, "frc": ""}
        self.save_button.tooltip = why + SAVE_TIP
        self.save_trace_button.tooltip = why + SAVE_TRACE_TIP

    def frc_checked(self, warning: str) -> None:
        """The FRC of the correction is known: a `warning` (it got worse) heads *Save corrected…*'s tooltip."""
        self._save_notes["frc"] = f"{warning} " if warning else ""
        self.save_button.tooltip = self._save_notes["frc"] + self._save_notes["unmeasured"] + SAVE_TIP

    # ----------------------------------------------------------------- open
    def open_file(self, path: str | os.PathLike) -> list | None:
        """Open a localization file as File > Open does (:func:`~smlm_drift._napari.reader.read_layers`: render,
        Points, a simulation's truth); when rows have no valid position or frame, ask whether to open the
        others (the file itself is never changed).  Returns the layers added, None when the user said No.

        Read in the GUI thread, like File > Open: the question comes between two reads.  A Picasso file whose
        YAML (with the camera pixel size) is missing is opened with the pixel size asked for.
        """
        widget, name = self.widget, os.path.basename(os.fspath(path))
        dropped = pixel = None
        if needs_pixel_size(path):
            pixel = ask_pixel_size(widget.native, target=os.fspath(path))
            if pixel is None:
                widget.set_status(f"{name} was not opened.")
                return None
        frames = "error"
        try:
            layers = read_layers(os.fspath(path), pixel_size_nm=pixel)
        except MissingFramesError:
            if not ask_yes_no(widget.native, "No frame column", missing_frames_question(os.fspath(path))):
                widget.set_status(f"{name} was not opened.")
                return None
            frames = "row"
            layers = read_layers(os.fspath(path), pixel_size_nm=pixel, missing_frames=frames)
        except InvalidRowsError as exc:
            if not ask_yes_no(widget.native, "Rows without a valid position", drop_invalid_question(exc)):
                widget.set_status(f"{name} was not opened.")
                return None
            layers = _read_dropping(os.fspath(path), exc, pixel)
            dropped = exc
        added = [getattr(widget.viewer, f"add_{kind}")(data, **kwargs) for data, kwargs, kind in layers]
        if frames == "row":
            table = layers[0][1]["metadata"][TABLE_KEY]
            first, last = table.first_frame + table.frame_origin, table.last_frame + table.frame_origin
            widget.set_status(f"Opened {name} with its rows numbered as frames {first:,}..{last:,}. Choose a method "
                              "and press Estimate.")
        if dropped is not None:
            widget.set_status(f"Opened {name} without its {dropped.count:,} rows that {dropped.problem}: "
                              f"{dropped.total - dropped.count:,} localizations. Choose a method and press Estimate.")
        return added

    def open_file_dialog(self, *_: Any) -> list | None:
        from napari.utils.notifications import show_error

        widget = self.widget
        try:
            source = widget.dataset.current().table().source_path
        except ValueError:
            source = None
        folder = os.path.dirname(source) if source else os.getcwd()
        path = ask_open_path(widget.native, "Open localization file", folder, OPEN_FILTERS)
        if path is None:
            return None
        try:
            return self.open_file(path)
        except (LocalizationFileError, OSError) as exc:
            show_error(f"Could not open {path}: {exc}")
            widget.set_status(f"Could not open {os.path.basename(path)}: {exc}", level="error")
            return None

    # ----------------------------------------------------------------- save
    def save_corrected(self, path: str | os.PathLike, *, pixel_size_nm: float | None = None) -> str:
        """Write the corrected table (format from the extension); returns the format written."""
        if self.correction is None:
            raise ValueError("nothing to save yet: press Estimate first")
        return write_localizations(self.correction.corrected, path, pixel_size_nm=pixel_size_nm)

    def save_trace(self, path: str | os.PathLike) -> None:
        """Write the drift per frame as CSV, in the source file's frame numbering."""
        if self.correction is None:
            raise ValueError("no drift to save yet: press Estimate first")
        self.correction.result.to_csv(path, frame_origin=self.correction.locs.frame_origin)

    def save_corrected_dialog(self, *_: Any) -> str | None:
        from napari.utils.notifications import show_error, show_info

        c = self.correction
        if c is None:
            return None
        suggested = suggested_path(c.locs, name=c.name, suffix=corrected_suffix(c.locs))
        path = ask_save_path(self.widget.native, "Save corrected localizations", suggested, LOCALIZATION_FILTERS)
        if path is None:
            return None
        pixel = None
        try:
            if output_format(path) == "picasso" and c.corrected.pixel_size_nm is None:
                pixel = ask_pixel_size(self.widget.native, target=path)
                if pixel is None:
                    return None
            kind = self.save_corrected(path, pixel_size_nm=pixel)
        except OverwriteError:  # the writer's advice is the command line's (overwrite=True, --overwrite)
            refusal = overwrite_refusal(path, c.locs.source_path)
            show_error(refusal)
            self.widget.set_status(refusal, level="error")
            return None
        except (ValueError, OSError) as exc:
            show_error(f"Could not save {path}: {exc}")
            return None
        show_info(f"Saved {len(c.corrected):,} corrected localizations to {path} ({kind})")
        return path

    def save_trace_dialog(self, *_: Any) -> str | None:
        from napari.utils.notifications import show_error, show_info

        c = self.correction
        if c is None:
            return None
        path = ask_save_path(self.widget.native, "Save drift trace",
                             suggested_path(c.locs, name=c.name, suffix="_drift.csv"), DRIFT_FILTERS)
        if path is None:
            return None
        try:
            self.save_trace(path)
        except (ValueError, OSError) as exc:
            show_error(f"Could not save {path}: {exc}")
            return None
        show_info(f"Saved the drift trace ({c.result.n_frames:,} frames) to {path}")
        return path

    # ---------------------------------------------------------------- apply
    def apply_drift_file(self, path: str | os.PathLike) -> None:
        """Correct the chosen data set with the drift in `path` (in a worker, like an estimate)."""
        widget = self.widget
        dataset = widget.dataset.current()
        locs = dataset.table()
        drift = read_drift_csv(path, frame_origin=locs.frame_origin)
        truth = dataset.metadata.get(TRUTH_KEY)
        name = dataset.name
        source = os.path.basename(os.fspath(path))
        job = widget.job_with_frc(locs, lambda progress: correction_from_drift(locs, drift, name=name, truth=truth,
                                                                              progress=progress, source=source))
        widget.start_job(job, f"Applying the drift in {source}…", (name, "file"))

    def apply_drift_dialog(self, *_: Any) -> None:
        from napari.utils.notifications import show_error

        widget = self.widget
        try:
            locs = widget.dataset.current().table()
        except ValueError as exc:
            widget.set_status(str(exc), level="error")
            return
        folder = os.path.dirname(locs.source_path) if locs.source_path else os.getcwd()
        path = ask_open_path(widget.native, "Apply drift from file", folder, DRIFT_FILTERS)
        if path is None:
            return
        try:
            self.apply_drift_file(path)
        except (ValueError, OSError) as exc:
            show_error(f"Could not apply {path}: {exc}")
            widget.set_status(f"Could not apply {path}: {exc}", level="error")
