"""The Drift correction widget's file actions: *Save corrected…* (``<stem>_undrift.hdf5`` suggested next to
the source, the camera pixel size asked for when a Picasso file needs it), *Save drift trace…* and
*Apply drift from file…* (estimate on one channel, correct the others)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from magicgui.widgets import Container, PushButton

from smlm_drift._napari.correction import Correction, correction_from_drift
from smlm_drift._napari.results import TRUTH_KEY, unmeasured_axes
from smlm_drift._widgets.file_dialogs import (
    DRIFT_FILTERS,
    LOCALIZATION_FILTERS,
    ask_open_path,
    ask_pixel_size,
    ask_save_path,
    suggested_path,
)
from smlm_drift.drift import read_drift_csv
from smlm_drift.io import output_format, write_localizations

if TYPE_CHECKING:
    from smlm_drift._widgets.drift_widget import DriftCorrectionWidget

__all__ = ["DriftFileActions"]

SAVE_TIP = "Write the corrected localizations (Picasso HDF5 or ThunderSTORM CSV)"
SAVE_TRACE_TIP = "Write the drift per frame (CSV), to apply to other channels"


class DriftFileActions:
    """Buttons and actions; `widget` is the Drift correction widget they act for."""

    def __init__(self, widget: DriftCorrectionWidget) -> None:
        self.widget = widget
        self.save_button = PushButton(text="Save corrected…", enabled=False, tooltip=SAVE_TIP)
        self.save_trace_button = PushButton(text="Save drift trace…", enabled=False, tooltip=SAVE_TRACE_TIP)
        self.apply_button = PushButton(text="Apply drift from file…",
                                       tooltip="Correct the chosen data set with a drift trace saved before "
                                               "(e.g. estimated on another channel)")
        self.buttons = Container(widgets=[self.save_button, self.save_trace_button, self.apply_button],
                                 layout="vertical", labels=False)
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

    def result_ready(self, correction: Correction) -> None:
        """A new correction: saving is offered only when its lateral drift was measured."""
        lost = sorted(set(unmeasured_axes(correction.result)) & {"x", "y"})
        self.save_button.enabled = self.save_trace_button.enabled = not lost
        why = f"Not offered: the {' and '.join(lost)} drift was not measured. " if lost else ""
        self.save_button.tooltip = why + SAVE_TIP
        self.save_trace_button.tooltip = why + SAVE_TRACE_TIP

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
        suggested = suggested_path(c.locs, name=c.name, suffix="_undrift.hdf5")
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

        def job(progress):
            yield correction_from_drift(locs, drift, name=name, truth=truth, progress=progress)

        widget.start_job(job, f"Applying the drift in {os.path.basename(os.fspath(path))}…", (name, "file"))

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
