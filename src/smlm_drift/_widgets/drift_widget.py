"""The Drift correction widget: choose a layer and a method, tune options with a live preview, save."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np
from qtpy.QtCore import QTimer
from qtpy.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QProgressBar,
    QPushButton,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from smlm_drift._napari.layers import TABLE_KEY, table_from_layer, table_layer_data
from smlm_drift._napari.results import (
    DRIFT_KEY,
    TRUTH_KEY,
    drift_series,
    likelihood_layer_data,
    links_layer_data,
)
from smlm_drift._widgets._worker import EstimateRunner
from smlm_drift._widgets.drift_plot import DriftPlot
from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.estimators import METHODS, estimate_drift
from smlm_drift.estimators.options import parse_option_value, text_options
from smlm_drift.io import write_localizations
from smlm_drift.metrics import drift_rmse_nm
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:
    import napari

#: Quiet time (ms) after the last option change before the live preview re-estimates.
PREVIEW_DEBOUNCE_MS = 600
#: Metadata flag marking layers this widget made (and may update in place).
OWNER_KEY = "smlm_drift_result_of"


def localization_layers(viewer: napari.Viewer) -> list[Any]:
    """Layers that carry a localization table (ours, or Points layers with a 'frame' feature)."""
    out = []
    for layer in viewer.layers:
        if OWNER_KEY in layer.metadata:
            continue
        if isinstance(layer.metadata.get(TABLE_KEY), LocalizationTable):
            out.append(layer)
        elif layer._type_string == "points" and "frame" in getattr(layer, "features", {}):
            out.append(layer)
    # Points first (the table itself), renders after (for tables too large for Points)
    return sorted(out, key=lambda layer: layer._type_string != "points")


def layer_table(layer: Any) -> LocalizationTable:
    """The localization table behind a layer (positions from the layer's data when it is Points)."""
    data = getattr(layer, "data", None) if layer._type_string == "points" else None
    return table_from_layer(data, {"metadata": layer.metadata, "features": getattr(layer, "features", None)})


class DriftCorrectionWidget(QWidget):
    """Estimate drift of a localizations layer, preview the correction live, save the corrected table."""

    def __init__(self, napari_viewer: napari.Viewer) -> None:
        super().__init__()
        self.viewer = napari_viewer
        self.result: DriftResult | None = None
        self.corrected: LocalizationTable | None = None
        self.source_name: str | None = None
        self.plot: DriftPlot | None = None
        self._plot_dock = None
        self.option_fields: dict[str, QLineEdit] = {}

        self.layer_combo = QComboBox()
        self.method_combo = QComboBox()
        self.method_combo.addItems(["auto", *METHODS])
        self.options_form = QFormLayout()
        self.bin_spin = QSpinBox()
        self.bin_spin.setRange(0, 10**7)
        self.bin_spin.setToolTip("SMSS methods: the bin whose likelihood surface is shown as an image layer")
        self.preview_check = QCheckBox("live preview")
        self.preview_check.setChecked(True)
        self.estimate_button = QPushButton("Estimate")
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setEnabled(False)
        self.save_button = QPushButton("Save corrected…")
        self.save_button.setEnabled(False)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1)
        self.status = QLabel("")
        self.status.setWordWrap(True)

        top = QFormLayout()
        top.addRow("localizations", self.layer_combo)
        top.addRow("method", self.method_combo)
        buttons = QHBoxLayout()
        for b in (self.estimate_button, self.cancel_button):
            buttons.addWidget(b)
        layout = QVBoxLayout(self)
        layout.addLayout(top)
        layout.addLayout(self.options_form)
        bin_row = QFormLayout()
        bin_row.addRow("likelihood of bin", self.bin_spin)
        layout.addLayout(bin_row)
        layout.addWidget(self.preview_check)
        layout.addLayout(buttons)
        layout.addWidget(self.progress)
        layout.addWidget(self.save_button)
        layout.addWidget(self.status)
        layout.addStretch(1)

        self.runner = EstimateRunner(on_progress=self._on_progress)
        self.debounce = QTimer(self)
        self.debounce.setSingleShot(True)
        self.debounce.setInterval(PREVIEW_DEBOUNCE_MS)
        self.debounce.timeout.connect(self._preview)

        self.method_combo.currentTextChanged.connect(self._rebuild_options)
        self.bin_spin.valueChanged.connect(self._show_likelihood)
        self.estimate_button.clicked.connect(self.estimate)
        self.cancel_button.clicked.connect(self.cancel)
        self.save_button.clicked.connect(self._save_dialog)
        self.viewer.layers.events.inserted.connect(self._refresh_layers)
        self.viewer.layers.events.removed.connect(self._refresh_layers)
        self._refresh_layers()
        self._rebuild_options(self.method_combo.currentText())

    # ----------------------------------------------------------------- inputs
    def _refresh_layers(self, *_: Any) -> None:
        current = self.layer_combo.currentText()
        names = [layer.name for layer in localization_layers(self.viewer)]
        self.layer_combo.blockSignals(True)
        self.layer_combo.clear()
        self.layer_combo.addItems(names)
        if current in names:
            self.layer_combo.setCurrentText(current)
        self.layer_combo.blockSignals(False)

    def _rebuild_options(self, method: str) -> None:
        while self.options_form.rowCount():
            self.options_form.removeRow(0)
        self.option_fields = {}
        if method == "auto":
            self.options_form.addRow(QLabel("auto chooses the method and all its options from the data;\n"
                                            "pick a method to tune its options"))
            self._option_changed()
            return
        for spec in text_options(method):
            field = QLineEdit()
            default = spec.default
            field.setPlaceholderText("auto (from the data)" if default in (None, "auto") else str(default))
            field.textChanged.connect(self._option_changed)
            self.option_fields[spec.name] = field
            self.options_form.addRow(spec.name, field)
        self._option_changed()

    def set_option(self, name: str, value: Any) -> None:
        """Type a value into an option field (as a user would)."""
        self.option_fields[name].setText("" if value is None else str(value))

    def options(self) -> dict[str, Any]:
        """The options typed in; empty fields keep their (data-derived) defaults."""
        method = self.method_combo.currentText()
        if method == "auto":
            return {}
        specs = {o.name: o for o in text_options(method)}
        out = {}
        for name, field in self.option_fields.items():
            text = field.text().strip()
            if text:
                out[name] = parse_option_value(text, specs[name])
        return out

    def _option_changed(self, *_: Any) -> None:
        if self.preview_check.isChecked() and self.result is not None:
            self.debounce.start()

    def _preview(self) -> None:
        if self.preview_check.isChecked():
            self.estimate()

    def current_layer(self) -> Any:
        name = self.layer_combo.currentText()
        if not name or name not in self.viewer.layers:
            raise ValueError("choose a localizations layer (open a localization file first)")
        return self.viewer.layers[name]

    # -------------------------------------------------------------- running
    def estimate(self) -> None:
        """Start an estimate of the chosen layer with the chosen method (cancels a running one)."""
        from napari.utils.notifications import show_error

        try:
            layer = self.current_layer()
            locs = layer_table(layer)
            method = self.method_combo.currentText()
            options = self.options()
        except (ValueError, KeyError) as exc:
            show_error(str(exc))
            self.status.setText(f"error: {exc}")
            return
        self.source_name = layer.name
        truth = layer.metadata.get(TRUTH_KEY)
        self._set_running(True)
        self.status.setText(f"estimating with {method}…")
        self.runner.start(
            lambda progress: estimate_drift(locs, method=method, progress=progress, **options),
            on_done=lambda result: self.show_result(locs, result, truth=truth),
            on_error=self._on_error,
            on_cancelled=self._on_cancelled,
        )

    def cancel(self) -> None:
        """Stop the running estimate; the viewer keeps the layers of the last finished one."""
        self.debounce.stop()
        self.runner.cancel()

    def _set_running(self, running: bool) -> None:
        self.estimate_button.setEnabled(not running)
        self.cancel_button.setEnabled(running)
        if running:
            self.progress.setRange(0, 0)

    def _on_progress(self, done: int, total: int) -> None:
        self.progress.setRange(0, max(total, 1))
        self.progress.setValue(done)

    def _on_error(self, exc: BaseException) -> None:
        from napari.utils.notifications import show_error

        self._set_running(False)
        self.progress.setRange(0, 1)
        self.status.setText(f"error: {exc}")
        show_error(f"drift estimation failed: {exc}")

    def _on_cancelled(self) -> None:
        self._set_running(False)
        self.progress.setRange(0, 1)
        self.progress.setValue(0)
        self.status.setText("cancelled; the layers show the last finished estimate")

    # -------------------------------------------------------------- results
    def show_result(self, locs: LocalizationTable, result: DriftResult, *, truth: DriftResult | None = None) -> None:
        """Push a finished estimate into the viewer: corrected layers, links, drift plot (update in place)."""
        self._set_running(False)
        self.progress.setRange(0, 1)
        self.progress.setValue(1)
        self.result = result
        self.corrected = apply_drift(locs, result)
        base = self.source_name or "localizations"
        meta = {OWNER_KEY: base, DRIFT_KEY: result}
        if truth is not None:
            meta[TRUTH_KEY] = truth
        for layer_data in table_layer_data(self.corrected, name=f"{base} corrected", metadata=meta):
            self._update_or_add(layer_data)
        links = getattr(result.diagnostics, "links", None)
        if links is not None:
            vectors = links_layer_data(locs, links, kept=getattr(result.diagnostics, "links_kept", None), name=f"{base} links")
            vectors[1]["metadata"] = dict(meta)
            self._update_or_add(vectors)
        self._show_plot([drift_series(result, truth=truth, label=result.parameters.get("auto", result.method))])
        self._show_likelihood()
        used = ", ".join(f"{k}={_short(v)}" for k, v in result.parameters.items() if k in self.option_fields)
        text = f"{result.parameters.get('auto', result.method)}: {result.seconds:.2f} s; {used}"
        if truth is not None:
            text += f"; RMSE vs truth {drift_rmse_nm(result, truth):.2f} nm"
        self.status.setText(text)
        self.save_button.setEnabled(True)
        for name, field in self.option_fields.items():
            if name in result.parameters and not field.text():
                field.setPlaceholderText(f"auto (= {_short(result.parameters[name])})")

    def _show_likelihood(self, *_: Any) -> None:
        """SMSS results: the log-likelihood surface over candidate shifts of the chosen bin, as an Image."""
        if self.result is None:
            return
        surfaces = getattr(self.result.diagnostics, "likelihood_surfaces", None)
        grid = getattr(self.result.diagnostics, "grid", None)
        if surfaces is None or grid is None or len(surfaces) == 0:
            return
        k = min(self.bin_spin.value(), len(surfaces) - 1)
        surface = np.asarray(surfaces[k], dtype=float)
        if surface.ndim != 2 or not np.all(np.isfinite(surface)):
            return
        base = self.source_name or "localizations"
        layer = likelihood_layer_data(surface, step_nm=grid.pixel_nm, name=f"{base} likelihood (bin)")
        layer[1]["metadata"] = {OWNER_KEY: base, "bin": k}
        self._update_or_add(layer)

    def _update_or_add(self, layer_data: tuple) -> Any:
        data, kwargs, kind = layer_data
        name = kwargs["name"]
        if name in self.viewer.layers and OWNER_KEY in self.viewer.layers[name].metadata:
            layer = self.viewer.layers[name]
            if kind == "points":
                layer.data = data
                layer.features = kwargs["features"]
            else:
                layer.data = data
            for attribute in ("scale", "translate", "contrast_limits"):
                if attribute in kwargs:
                    setattr(layer, attribute, kwargs[attribute])
            layer.metadata.update(kwargs.get("metadata", {}))
            return layer
        adder = getattr(self.viewer, f"add_{kind}")
        return adder(data, **kwargs)

    def _show_plot(self, series: list) -> None:
        if self.plot is None:
            self.plot = DriftPlot()
            self._plot_dock = self.viewer.window.add_dock_widget(self.plot, name="Drift trace", area="bottom")
        self.plot.show_series(series)

    # ----------------------------------------------------------------- save
    def save_corrected(self, path: str | os.PathLike) -> str:
        """Write the corrected table with the plugin's writers (format from the extension)."""
        if self.corrected is None:
            raise ValueError("nothing to save yet: press Estimate first")
        return write_localizations(self.corrected, path)

    def _save_dialog(self) -> None:
        from napari.utils.notifications import show_error, show_info

        path, _ = QFileDialog.getSaveFileName(self, "Save corrected localizations", "",
                                              "ThunderSTORM CSV (*.csv);;Picasso HDF5 (*.hdf5)")
        if not path:
            return
        try:
            kind = self.save_corrected(path)
        except (ValueError, OSError) as exc:
            show_error(f"could not save: {exc}")
            return
        show_info(f"saved {len(self.corrected):,} corrected localizations to {path} ({kind})")


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return str(value)
