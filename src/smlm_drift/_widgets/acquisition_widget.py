"""The Acquisition widget: several layers that are one acquisition (a movie in parts, or movies with the stage
re-registered between them), corrected into one frame of reference."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from qtpy.QtCore import Qt
from qtpy.QtWidgets import (
    QComboBox,
    QFileDialog,
    QFormLayout,
    QLabel,
    QListWidget,
    QListWidgetItem,
    QProgressBar,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from smlm_drift._napari.datasets import find_datasets, update_or_add
from smlm_drift._napari.layers import table_layer_data
from smlm_drift._napari.results import DRIFT_KEY
from smlm_drift._widgets._worker import JobRunner
from smlm_drift.acquisitions import (
    AcquisitionDrift,
    apply_acquisition_drift,
    estimate_acquisition_drift,
)
from smlm_drift.estimators import METHODS
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:
    import napari

#: The status line's colour while it carries a warning.
WARNING_STYLE = "color: #e6a23c"


class AcquisitionWidget(QWidget):
    """Check the layers of one acquisition (in acquisition order, top to bottom), choose how they relate, run."""

    def __init__(self, napari_viewer: napari.Viewer) -> None:
        super().__init__()
        self.viewer = napari_viewer
        self.result: AcquisitionDrift | None = None
        self.tables: list[LocalizationTable] = []
        self.corrected: list[LocalizationTable] = []
        self.source_names: list[str] = []
        self.layer_list = QListWidget()
        self.layer_list.setToolTip("check the data sets (files) of the acquisition; drag to put them in "
                                   "acquisition order")
        self.layer_list.setDragDropMode(QListWidget.InternalMove)
        self.mode_combo = QComboBox()
        self.mode_combo.addItems(["continuous", "registered"])
        self.mode_combo.setToolTip("continuous: one time series saved in parts; registered: the stage was "
                                   "re-registered between the movies (one offset per file)")
        self.method_combo = QComboBox()
        self.method_combo.addItems(["auto", *METHODS])
        self.run_button = QPushButton("Correct acquisition")
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setEnabled(False)
        self.save_button = QPushButton("Save corrected to folder…")
        self.save_button.setEnabled(False)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1)
        self.status = QLabel("")
        self.status.setWordWrap(True)
        form = QFormLayout()
        form.addRow("Files (layers)", self.layer_list)
        form.addRow("Acquisition", self.mode_combo)
        form.addRow("Method", self.method_combo)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        for w in (self.run_button, self.cancel_button, self.progress, self.save_button, self.status):
            layout.addWidget(w)
        layout.addStretch(1)
        self.runner = JobRunner(on_progress=self._on_progress)
        self.run_button.clicked.connect(self.run)
        self.cancel_button.clicked.connect(self.cancel)
        self.save_button.clicked.connect(self._save_dialog)
        self.viewer.layers.events.inserted.connect(self._refresh)
        self.viewer.layers.events.removed.connect(self._refresh)
        self._warnings: list[str] = []
        self._refresh()

    # ----------------------------------------------------------------- inputs
    def _refresh(self, *_: Any) -> None:
        checked = set(self.checked_names())
        order = [self.layer_list.item(i).text() for i in range(self.layer_list.count())]
        # every data set, by the name the Drift correction dock lists it under: a file of more localizations
        # than the Points limit opens as a render only, and is a part of an acquisition all the same
        names = [d.name for d in find_datasets(self.viewer.layers)]
        names = [n for n in order if n in names] + [n for n in names if n not in order]
        self.layer_list.clear()
        for name in names:
            item = QListWidgetItem(name)
            item.setFlags(item.flags() | Qt.ItemIsUserCheckable)
            item.setCheckState(Qt.Checked if name in checked else Qt.Unchecked)
            self.layer_list.addItem(item)

    def set_checked(self, names: list[str]) -> None:
        """Check exactly these layers (as a user would), in this order."""
        rest = [self.layer_list.item(i).text() for i in range(self.layer_list.count())]
        order = [n for n in names if n in rest] + [n for n in rest if n not in names]
        self.layer_list.clear()
        for name in order:
            item = QListWidgetItem(name)
            item.setFlags(item.flags() | Qt.ItemIsUserCheckable)
            item.setCheckState(Qt.Checked if name in names else Qt.Unchecked)
            self.layer_list.addItem(item)

    def checked_names(self) -> list[str]:
        return [self.layer_list.item(i).text() for i in range(self.layer_list.count())
                if self.layer_list.item(i).checkState() == Qt.Checked]

    # ---------------------------------------------------------------- running
    def run(self) -> None:
        """Estimate the acquisition's drift from the checked layers in a worker."""
        from napari.utils.notifications import show_error

        names = self.checked_names()
        try:
            if len(names) < 2:
                raise ValueError(f"check at least two layers of the acquisition, {len(names)} checked")
            datasets = {d.name: d for d in find_datasets(self.viewer.layers)}
            missing = [n for n in names if n not in datasets]
            if missing:
                raise ValueError(f"{', '.join(missing)} is no longer in the viewer: check other layers")
            tables = [datasets[n].table() for n in names]
        except ValueError as exc:
            show_error(str(exc))
            self.status.setText(f"error: {exc}")
            return
        mode, method = self.mode_combo.currentText(), self.method_combo.currentText()
        self._warnings: list[str] = []
        self.run_button.setEnabled(False)
        self.cancel_button.setEnabled(True)
        self.progress.setRange(0, 0)
        self.status.setText(f"{mode} acquisition of {len(names)} layers, {method}…")
        def job(progress):
            yield estimate_acquisition_drift(tables, mode=mode, method=method, progress=progress)

        self.runner.start(job, on_yield=lambda result: self.show_result(names, tables, result),
                          on_warning=self._on_warning, on_error=self._on_error, on_done=lambda: None)

    def cancel(self) -> None:
        """Stop the run: the widget is idle at once, the estimate stops at its next checkpoint."""
        if self.runner.cancel() is not None:
            self._finish("cancelled; the layers show the last finished correction")

    def _on_progress(self, done: int, total: int, phase: str = "") -> None:
        self.progress.setRange(0, max(total, 1))
        self.progress.setValue(done)
        if phase:
            self.status.setText(phase)

    def _on_warning(self, message: str) -> None:
        self._warnings.append(message)
        self.status.setText(f"warning: {message}")
        self.status.setStyleSheet(WARNING_STYLE)

    def _finish(self, text: str) -> None:
        """Idle again; the status keeps the run's warnings (amber) after its own text."""
        self.run_button.setEnabled(True)
        self.cancel_button.setEnabled(False)
        self.progress.setRange(0, 1)
        warned = "; ".join(f"warning: {w}" for w in self._warnings)
        self.status.setText(f"{text}; {warned}" if warned else text)
        self.status.setStyleSheet(WARNING_STYLE if warned else "")

    def _on_error(self, exc: BaseException) -> None:
        self._finish(f"error: {exc}")  # the runner has shown the notification

    # ---------------------------------------------------------------- results
    def show_result(self, names: list[str], tables: list[LocalizationTable], result: AcquisitionDrift) -> None:
        """Corrected layers ``<name> corrected`` for every file (updated in place on a later run), shown instead
        of the files' own layers (hidden, as the Drift correction dock's corrected view does: every structure
        appeared twice)."""
        self.result, self.tables, self.source_names = result, list(tables), list(names)
        self.corrected = apply_acquisition_drift(tables, result)
        for name, fixed, drift in zip(names, self.corrected, result.drifts):
            for layer_data in table_layer_data(fixed, name=f"{name} corrected", metadata={DRIFT_KEY: drift}):
                update_or_add(self.viewer, layer_data, owner=name).visible = True
        for dataset in find_datasets(self.viewer.layers):
            if dataset.name in names:
                for layer in dataset.layers:
                    layer.visible = False
        offsets = "; ".join(f"{n}: ({o[0]:+.1f}, {o[1]:+.1f}) nm" for n, o in zip(names, result.offsets_nm))
        # continuous: the drift carried to each part's first frame; registered: the measured offset of each file
        what = "drift at each part's first frame" if result.mode == "continuous" else "offsets"
        self._finish(f"{result.mode}: {what} {offsets}")
        self.progress.setValue(1)
        self.save_button.setEnabled(True)

    def save_corrected(self, folder: str | os.PathLike) -> list[str]:
        """Write every corrected file to `folder` as ``<stem>_undrift.<ext>`` (stem of its file, else the layer)."""
        from smlm_drift.batch.inputs import check_no_input_replaced, plan_outputs
        from smlm_drift.io import write_localizations

        if not self.corrected:
            raise ValueError("nothing to save yet: press Correct acquisition first")
        sources = [t.source_path or os.path.join(os.fspath(folder), f"{n}.csv")
                   for t, n in zip(self.tables, self.source_names)]
        plans = plan_outputs([os.path.abspath(p) for p in sources], folder)
        check_no_input_replaced(plans, folder)
        for fixed, drift, table, plan in zip(self.corrected, self.result.drifts, self.tables, plans):
            write_localizations(fixed, plan.locs)
            drift.to_csv(plan.drift_csv, frame_origin=table.frame_origin)
        return [p.locs for p in plans]

    def _save_dialog(self) -> None:
        from napari.utils.notifications import show_error, show_info

        folder = QFileDialog.getExistingDirectory(self, "Folder for the corrected files")
        if not folder:
            return
        try:
            paths = self.save_corrected(folder)
        except (ValueError, OSError) as exc:
            show_error(f"could not save: {exc}")
            return
        show_info(f"saved {len(paths)} corrected files to {folder}")
