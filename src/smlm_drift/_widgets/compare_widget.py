"""The Compare methods widget: run several estimators on one layer; seconds, RMSE vs truth, traces."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from qtpy.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFormLayout,
    QGridLayout,
    QLabel,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from smlm_drift._napari.results import TRUTH_KEY, drift_series
from smlm_drift._widgets._worker import EstimateRunner
from smlm_drift._widgets.drift_plot import DriftPlot
from smlm_drift._widgets.drift_widget import layer_table, localization_layers
from smlm_drift.estimators import METHODS, estimate_drift
from smlm_drift.metrics import drift_rmse_nm

if TYPE_CHECKING:
    import napari


class CompareMethodsWidget(QWidget):
    """Run the checked methods with their defaults; table of seconds (and RMSE when the truth is known)."""

    def __init__(self, napari_viewer: napari.Viewer) -> None:
        super().__init__()
        self.viewer = napari_viewer
        self.layer_combo = QComboBox()
        self.checks = {m: QCheckBox(m) for m in METHODS}
        for m in ("rcc", "plss", "plss-tracks"):
            if m in self.checks:
                self.checks[m].setChecked(True)
        self.run_button = QPushButton("Compare")
        self.cancel_button = QPushButton("Cancel")
        self.table = QTableWidget(0, 3)
        self.table.setHorizontalHeaderLabels(["method", "seconds", "RMSE vs truth (nm)"])
        self.plot = DriftPlot()
        self.status = QLabel("")
        form = QFormLayout()
        form.addRow("localizations", self.layer_combo)
        grid = QGridLayout()
        for n, box in enumerate(self.checks.values()):
            grid.addWidget(box, n // 3, n % 3)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addLayout(grid)
        layout.addWidget(self.run_button)
        layout.addWidget(self.cancel_button)
        layout.addWidget(self.table)
        layout.addWidget(self.plot)
        layout.addWidget(self.status)
        self.results: list = []
        self.runner = EstimateRunner(on_progress=lambda done, total: None)
        self.run_button.clicked.connect(self.compare)
        self.cancel_button.clicked.connect(self.runner.cancel)
        self.viewer.layers.events.inserted.connect(self._refresh)
        self.viewer.layers.events.removed.connect(self._refresh)
        self._refresh()

    def _refresh(self, *_: Any) -> None:
        current = self.layer_combo.currentText()
        self.layer_combo.clear()
        names = [layer.name for layer in localization_layers(self.viewer)]
        self.layer_combo.addItems(names)
        if current in names:
            self.layer_combo.setCurrentText(current)

    def compare(self) -> None:
        from napari.utils.notifications import show_error

        name = self.layer_combo.currentText()
        if name not in self.viewer.layers:
            show_error("choose a localizations layer first")
            return
        layer = self.viewer.layers[name]
        try:
            locs = layer_table(layer)
        except ValueError as exc:
            show_error(str(exc))
            self.status.setText(f"error: {exc}")
            return
        truth = layer.metadata.get(TRUTH_KEY)
        methods = [m for m, box in self.checks.items() if box.isChecked()]

        def run_all(progress):
            out = []
            for n, method in enumerate(methods):
                out.append(estimate_drift(locs, method=method))
                progress(n + 1, len(methods))
            return out

        self.status.setText(f"running {', '.join(methods)}…")
        self.runner.start(run_all, on_done=lambda results: self.show_results(results, truth),
                          on_error=lambda exc: (self.status.setText(f"error: {exc}"), show_error(str(exc))),
                          on_cancelled=lambda: self.status.setText("cancelled"))

    def show_results(self, results: list, truth: Any) -> None:
        self.results = list(results)
        self.table.setRowCount(len(results))
        for row, r in enumerate(results):
            self.table.setItem(row, 0, QTableWidgetItem(r.method))
            self.table.setItem(row, 1, QTableWidgetItem(f"{r.seconds:.3f}"))
            rmse = f"{drift_rmse_nm(r, truth):.2f}" if truth is not None else "-"
            self.table.setItem(row, 2, QTableWidgetItem(rmse))
        self.plot.show_series([drift_series(r, truth=truth) for r in results])
        self.status.setText(f"compared {len(results)} methods")
