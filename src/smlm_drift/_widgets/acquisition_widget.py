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

from smlm_drift._napari.layers import table_layer_data
from smlm_drift._napari.results import DRIFT_KEY
from smlm_drift._widgets._worker import EstimateRunner
from smlm_drift._widgets.drift_widget import OWNER_KEY, layer_table, localization_layers
from smlm_drift.acquisitions import (
    AcquisitionDrift,
    apply_acquisition_drift,
    estimate_acquisition_drift,
)
from smlm_drift.estimators import METHODS
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:
    import napari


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
        self.layer_list.setToolTip("check the layers of the acquisition; drag to put them in acquisition order")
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
        form.addRow("files (layers)", self.layer_list)
        form.addRow("acquisition", self.mode_combo)
        form.addRow("method", self.method_combo)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        for w in (self.run_button, self.cancel_button, self.progress, self.save_button, self.status):
            layout.addWidget(w)
        layout.addStretch(1)
        self.runner = EstimateRunner(on_progress=self._on_progress)
        self.run_button.clicked.connect(self.run)
        self.cancel_button.clicked.connect(self.runner.cancel)
        self.save_button.clicked.connect(self._save_dialog)
        self.viewer.layers.events.inserted.connect(self._refresh)
        self.viewer.layers.events.removed.connect(self._refresh)
        self._refresh()

    # ----------------------------------------------------------------- inputs
    def _refresh(self, *_: Any) -> None:
        checked = set(self.checked_names())
        order = [self.layer_list.item(i).text() for i in range(self.layer_list.count())]
        names = [layer.name for layer in localization_layers(self.viewer) if layer._type_string == "points"]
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
            tables = [layer_table(self.viewer.layers[n]) for n in names]
        except (ValueError, KeyError) as exc:
            show_error(str(exc))
            self.status.setText(f"error: {exc}")
            return
        mode, method = self.mode_combo.currentText(), self.method_combo.currentText()
        self.run_button.setEnabled(False)
        self.cancel_button.setEnabled(True)
        self.progress.setRange(0, 0)
        self.status.setText(f"{mode} acquisition of {len(names)} layers, {method}…")
        self.runner.start(
            lambda progress: estimate_acquisition_drift(tables, mode=mode, method=method, progress=progress),
            on_done=lambda result: self.show_result(names, tables, result),
            on_error=self._on_error,
            on_cancelled=lambda: self._finish("cancelled; the layers show the last finished correction"),
        )

    def _on_progress(self, done: int, total: int) -> None:
        self.progress.setRange(0, max(total, 1))
        self.progress.setValue(done)

    def _finish(self, text: str) -> None:
        self.run_button.setEnabled(True)
        self.cancel_button.setEnabled(False)
        self.progress.setRange(0, 1)
        self.status.setText(text)

    def _on_error(self, exc: BaseException) -> None:
        from napari.utils.notifications import show_error

        self._finish(f"error: {exc}")
        show_error(f"acquisition correction failed: {exc}")

    # ---------------------------------------------------------------- results
    def show_result(self, names: list[str], tables: list[LocalizationTable], result: AcquisitionDrift) -> None:
        """Corrected layers ``<name> corrected`` for every file (updated in place on a later run)."""
        self.result, self.tables, self.source_names = result, list(tables), list(names)
        self.corrected = apply_acquisition_drift(tables, result)
        for name, fixed, drift in zip(names, self.corrected, result.drifts):
            for layer_data in table_layer_data(fixed, name=f"{name} corrected",
                                               metadata={OWNER_KEY: name, DRIFT_KEY: drift}):
                self._update_or_add(layer_data)
        offsets = "; ".join(f"{n}: ({o[0]:+.1f}, {o[1]:+.1f}) nm" for n, o in zip(names, result.offsets_nm))
        self._finish(f"{result.mode}: offsets {offsets}")
        self.progress.setValue(1)
        self.save_button.setEnabled(True)

    def _update_or_add(self, layer_data: tuple) -> Any:
        data, kwargs, kind = layer_data
        name = kwargs["name"]
        if name in self.viewer.layers and OWNER_KEY in self.viewer.layers[name].metadata:
            layer = self.viewer.layers[name]
            layer.data = data
            if kind == "points":
                layer.features = kwargs["features"]
            for attribute in ("scale", "translate", "contrast_limits"):
                if attribute in kwargs:
                    setattr(layer, attribute, kwargs[attribute])
            layer.metadata.update(kwargs["metadata"])
            return layer
        return getattr(self.viewer, f"add_{kind}")(data, **kwargs)

    # ------------------------------------------------------------------- save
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
