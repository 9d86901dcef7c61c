"""The Compare methods widget: run the checked methods on one data set (each with its options as typed
controls); a table of seconds, RMSE against the truth (when known) and FRC resolution, and their traces
(:class:`~smlm_drift._widgets.compare_plot.ComparePlot`: every method drawn alike).  The rows scroll: the
methods, options, table and plot need more height than a 1080 px screen gives a dock
(:class:`~smlm_drift._widgets.scroll_container.ScrollContainer`)."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

from magicgui.widgets import CheckBox, ComboBox, Container, Label, ProgressBar, PushButton, Table

from smlm_drift._napari.correction import frc_resolution
from smlm_drift._napari.methods import method_choices, method_label, method_short
from smlm_drift._napari.results import TRUTH_KEY, drift_series
from smlm_drift._widgets._worker import JobRunner
from smlm_drift._widgets.dataset_picker import DatasetPicker
from smlm_drift._widgets.drift_status import grouped_warnings
from smlm_drift._widgets.compare_plot import ComparePlot
from smlm_drift._widgets.option_controls import OptionsPanel
from smlm_drift._widgets.scroll_container import ScrollContainer
from smlm_drift.estimators import METHODS

if TYPE_CHECKING:
    import napari

__all__ = ["CompareMethodsWidget", "DEFAULT_COMPARED", "COLUMNS"]

#: Checked at start: one method of each family that is quick on any data.
DEFAULT_COMPARED = ("rcc", "plss", "plss-tracks")
COLUMNS = ("Method", "Seconds", "RMSE vs truth (nm)", "FRC resolution (nm)")


def _number(value: float | None, digits: int = 2) -> str:
    if value is None:
        return "-"
    return "not defined" if not math.isfinite(value) else f"{value:.{digits}f}"


class CompareMethodsWidget(ScrollContainer):
    """Compare drift methods on one data set."""

    def __init__(self, napari_viewer: napari.Viewer) -> None:
        self.viewer = napari_viewer
        self.results: list = []
        self.compared = ""  # the data set the table and traces are of
        self._done: tuple[str, dict] = ("", {})  # the status (and its level) the last comparison ended with
        self.rows: list[list[str]] = []
        self.panels: dict[str, OptionsPanel] = {}
        self.dataset = DatasetPicker(napari_viewer)
        self.checks = {m: CheckBox(value=m in DEFAULT_COMPARED, text=label) for label, m in method_choices(METHODS)}
        self.tune = ComboBox(label="Options of", choices=method_choices(METHODS), value="rcc",
                             tooltip="Set the options each method runs with (auto: derived from the data)")
        self.options_box = Container(labels=False)
        self.with_frc = CheckBox(value=True, text="FRC resolution of each correction")
        self.compare_button = PushButton(text="Compare")
        self.cancel_button = PushButton(text="Cancel", enabled=False)
        self.phase = Label(value="")
        self.phase.native.setWordWrap(True)
        self.progress_bar = ProgressBar(min=0, max=1, value=0, label="")
        self.table = Table(value={"data": [], "index": [], "columns": list(COLUMNS)})
        from qtpy.QtCore import Qt

        self.table.native.setMinimumHeight(120)
        self.status = Label(value="")
        self.status.native.setWordWrap(True)
        self.status.native.setAlignment(Qt.AlignmentFlag.AlignLeft)
        methods = Container(widgets=list(self.checks.values()), labels=False)
        buttons = Container(widgets=[self.compare_button, self.cancel_button], layout="horizontal", labels=False)
        super().__init__(widgets=[self.dataset, methods, self.tune, self.options_box, self.with_frc, buttons,
                                  self.phase, self.progress_bar, self.table, self.status])
        self.plot = ComparePlot(theme=str(getattr(napari_viewer, "theme", "dark")))
        rows = self.content.layout()
        rows.insertWidget(rows.count() - 1, self.plot)  # before the stretch that keeps the rows at the top
        napari_viewer.events.theme.connect(lambda *_: self.plot.set_theme(str(napari_viewer.theme)))
        self.runner = JobRunner(on_progress=self._on_progress)
        self.tune.changed.connect(self._show_panel)
        self.compare_button.changed.connect(self.compare)
        self.cancel_button.changed.connect(self.cancel)
        self.dataset.changed.connect(self._dataset_changed)
        self._show_panel()
        self._show_rows()

    def panel(self, method: str) -> OptionsPanel:
        if method not in self.panels:
            self.panels[method] = OptionsPanel(method)
        return self.panels[method]

    def _show_panel(self, *_: Any) -> None:
        self.options_box.clear()
        self.options_box.append(self.panel(self.tune.value))

    def set_checked(self, methods: tuple[str, ...] | list[str]) -> None:
        for m, box in self.checks.items():
            box.value = m in methods

    # ---------------------------------------------------------------- run
    def compare(self, *_: Any) -> None:
        """Run the checked methods one after the other in a worker; rows appear as each finishes."""
        from smlm_drift.estimators import estimate_drift
        from smlm_drift.estimators.common.progress import prefixed
        from smlm_drift.metrics import drift_rmse_nm

        if self.runner.busy:
            return
        methods = [m for m, box in self.checks.items() if box.value]
        try:
            dataset = self.dataset.current()
            locs = dataset.table()
            if not methods:
                raise ValueError("check at least one method to compare")
        except ValueError as exc:
            self._status(str(exc), error=True)
            return
        truth = dataset.metadata.get(TRUTH_KEY)
        options = {m: self.panel(m).values() for m in methods}
        with_frc = bool(self.with_frc.value)

        def job(progress):
            from smlm_drift.drift import apply_drift

            for n, method in enumerate(methods):
                step = prefixed(progress, f"{method_label(method)} ({n + 1} of {len(methods)})")
                start = time.perf_counter()
                result = estimate_drift(locs, method=method, progress=step, **options[method])
                seconds = time.perf_counter() - start
                rmse = drift_rmse_nm(result, truth) if truth is not None else None
                frc = frc_resolution(apply_drift(locs, result), progress=step) if with_frc else None
                yield method, result, seconds, rmse, frc

        self.results, self.rows = [], []
        self.compared = dataset.name
        self._truth = truth
        self._show_rows()
        self.plot.show_series([])
        self._warnings: list[str] = []
        self._running(True)
        self._status(f"Comparing {', '.join(method_label(m) for m in methods)} on {dataset.name}…")
        self.runner.start(job, on_yield=self._on_result, on_warning=self._on_warning, on_error=self._on_error,
                          on_done=self._on_done)

    def cancel(self, *_: Any) -> None:
        if self.runner.cancel() is not None:
            self._running(False)
            self._status(f"Cancelled after {len(self.results)} method(s).")

    def _running(self, running: bool) -> None:
        self.compare_button.enabled = not running
        self.cancel_button.enabled = running
        if not running:
            self.phase.value = ""

    def _on_progress(self, done: int, total: int, phase: str) -> None:
        if self.runner.busy:
            self.phase.value = phase
            self.progress_bar.max = max(int(total), 1)
            self.progress_bar.value = min(int(done), self.progress_bar.max)

    def _on_result(self, value: tuple) -> None:
        method, result, seconds, rmse, frc = value
        self.results.append(result)
        self.rows.append([method_short(method), f"{seconds:.2f}", _number(rmse), frc.text if frc else "-"])
        self._show_rows()
        # in run order, each method in a colour of its own: none is drawn as "the current" one
        self.plot.show_series([drift_series(r, truth=self._truth, label=method_short(r.method))
                               for r in self.results])

    def _show_rows(self) -> None:
        from qtpy.QtWidgets import QHeaderView

        self.table.value = {"data": self.rows, "index": [str(n + 1) for n in range(len(self.rows))],
                            "columns": list(COLUMNS)}
        # columns fit their header and cells (setting the value re-creates the columns); a scroll bar if need be
        self.table.native.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)

    def _on_warning(self, message: str) -> None:
        self._warnings.append(message)
        self._status(f"Warning: {message}", warning=True)

    def _on_error(self, exc: BaseException) -> None:
        self._running(False)
        self._done = (f"Compare failed: {exc}", {"error": True})
        self._status(self._done[0], **self._done[1])

    def _on_done(self) -> None:
        self._running(False)
        self.progress_bar.value = self.progress_bar.max
        text = f"Compared {len(self.results)} method(s) on {self.compared}"
        if self._warnings:
            kinds = grouped_warnings(self._warnings)  # hundreds of one kind (one per segment) given once
            self._done = (f"{text}; {len(kinds)} warning(s): " + " | ".join(kinds), {"warning": True})
        else:
            self._done = (text, {})
        self._status(self._done[0], **self._done[1])

    def _dataset_changed(self, *_: Any) -> None:
        """Another data set chosen: the table and traces stay, and the status says whose they are."""
        if self.rows and not self.runner.busy and self.dataset.value != self.compared:
            self._status(f"The table and traces are of {self.compared}; press Compare to compare the methods on "
                         f"{self.dataset.value}.")
        elif self.rows and not self.runner.busy:
            self._status(self._done[0], **self._done[1])  # its own data set again: the status it had

    def _status(self, text: str, *, warning: bool = False, error: bool = False) -> None:
        self.status.value = text
        colour = "#ff6b6b" if error else "#e3b617" if warning else ""
        self.status.native.setStyleSheet(f"color: {colour};" if colour else "")
