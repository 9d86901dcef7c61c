"""The Drift correction widget: pick a data set and a method, tune its options (typed controls with *auto*),
Estimate / Cancel with the phase and a bar per phase, see every warning, compare before and after, save.

A thin shell: the work (estimate, correct, render, checks, FRC) runs in a worker
(:mod:`smlm_drift._napari.correction`); :meth:`DriftCorrectionWidget.show_correction` hands finished layer data
to napari.  File actions (open a file / save corrected / save trace / apply a drift file) are in
:mod:`smlm_drift._widgets.drift_actions`, the status line's texts and which warnings it already shows in
:mod:`smlm_drift._widgets.drift_status`, the result of each data set (the one chosen is the one shown) in
:mod:`smlm_drift._widgets.drift_results`.  The controls scroll: with the drift-trace dock open below, the
window's height is shared, and a squeezed dock would cut its rows and the status's last lines
(:class:`~smlm_drift._widgets.scroll_container.ScrollContainer`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from magicgui.widgets import CheckBox, ComboBox, Container, Label, ProgressBar, PushButton, SpinBox
from qtpy.QtCore import Qt, QTimer
from qtpy.QtWidgets import QSizePolicy

from smlm_drift._napari.before_after import VIEWS, BeforeAfter, frc_text, frc_warning
from smlm_drift._napari.correction import Correction, FrcResolution, can_estimate_z, correct_dataset, frc_resolution
from smlm_drift._napari.datasets import project_all_z, remove_owned, update_or_add
from smlm_drift._napari.methods import (
    AUTO_RULE,
    ESTIMATE_ERROR_LABEL,
    in_widget_terms,
    method_choices,
    method_label,
    method_short,
)
from smlm_drift._napari.results import TRUTH_KEY, drift_series, likelihood_layer_data
from smlm_drift._widgets._worker import JobRunner
from smlm_drift._widgets.dataset_picker import DatasetPicker
from smlm_drift._widgets.drift_actions import DriftFileActions
from smlm_drift._widgets.drift_results import ShownResult, belongs_to, display_result
from smlm_drift._widgets.drift_status import (OPEN_A_FILE, STATUS_COLOURS, Notices, hint_text,  # noqa: F401
                                              phase_in_words, run_summary, run_warnings, set_level, show_status)
from smlm_drift._widgets.option_controls import OptionsPanel
from smlm_drift._widgets.scroll_container import ScrollContainer
from smlm_drift._widgets.trace_dock import TraceDock
from smlm_drift.estimators import METHODS

if TYPE_CHECKING:
    import napari

__all__ = ["DriftCorrectionWidget", "PREVIEW_DEBOUNCE_MS", "PREVIEW_MAX_SECONDS", "MAX_TRACES", "NO_BIN",
           "FRC_CANCELLED"]

#: Quiet time (ms) after the last option change before the live preview re-estimates.
PREVIEW_DEBOUNCE_MS = 600
#: Live preview re-runs a method only when its last run on this data set took at most this long (s);
#: longer ones wait for Estimate, so tuning never silently starts a long run.
PREVIEW_MAX_SECONDS = 3.0
#: Traces in the plot when earlier ones are kept: the current one and this many minus one before it.
MAX_TRACES = 3
#: The FRC line (and side by side's overlay) when Cancel stopped the run while it computed the FRC resolutions.
FRC_CANCELLED = "FRC resolution: not computed (cancelled); press Estimate to compute it"
#: The likelihood-of-a-bin spin box's value when no bin is chosen: no likelihood layer in the viewer.
NO_BIN = -1


class DriftCorrectionWidget(ScrollContainer):
    """Estimate the drift of a data set, preview and compare the correction, save it."""

    def __init__(self, napari_viewer: napari.Viewer) -> None:
        self.viewer = napari_viewer
        self.correction: Correction | None = None
        self.traces: list = []
        self.run_warnings: list[str] = []
        self.status_level = "info"
        self.frc: dict[str, FrcResolution | None] = {"before": None, "after": None}
        self._frc_cancelled = False  # the last correction's FRC was being computed when Cancel stopped the run
        self._frc_before: dict[int, tuple[Any, FrcResolution]] = {}
        self._last_run: tuple[str, str, float] | None = None  # data set, method, seconds
        self._run: tuple[str, str] = ("", "")  # data set and method of the current (or last) run
        self._started = 0.0
        self._pbar: Any = None
        self.panels: dict[str, OptionsPanel] = {}
        self._showing_used = False
        self._run_summary = ""  # the status the last finished run set
        self._summary_level = "info"  # and its level
        self.notices = Notices()  # the warnings (or error) the status shows: not notified again
        self._results: dict[str, ShownResult] = {}  # the last result of each data set, shown when it is chosen

        self.dataset = DatasetPicker(napari_viewer)
        self.method = ComboBox(label="Method", choices=method_choices(["auto", *METHODS]), value="auto",
                               tooltip="How the drift is estimated (docs/algorithms.md describes each method)")
        self.auto_reason = Label(value=AUTO_RULE)
        self.options_box = Container(labels=False)
        self.correct_z = CheckBox(value=True, text="Correct z",
                                  tooltip="3D data: estimate and subtract the axial drift too")
        self.live_preview = CheckBox(value=True, text=f"Live preview (runs under {PREVIEW_MAX_SECONDS:g} s)",
                                     tooltip=f"Estimate again {PREVIEW_DEBOUNCE_MS / 1000:g} s after an option is "
                                             "changed, when the last run of this method on this data set took "
                                             f"under {PREVIEW_MAX_SECONDS:g} s")
        self.keep_previous = CheckBox(value=False, text="Keep the previous trace for comparison",
                                      tooltip=f"The drift trace plot keeps up to {MAX_TRACES - 1} earlier traces of "
                                              "this data set, dotted, beside the new one")
        self.estimate_error = CheckBox(value=False, text=f"{ESTIMATE_ERROR_LABEL} (split halves, 3x the time or more)",
                                       tooltip="Estimate again on two random halves of the blinking events: the "
                                               "drift's own error without ground truth, and a calibrated std "
                                               "(three runs and two FRC renders; with Automatic both candidate "
                                               "methods run so, and are combined by their errors). Estimate only, "
                                               "not the live preview")
        self.estimate_button = PushButton(text="Estimate", tooltip="Estimate the drift of the chosen data set with "
                                                                    "the chosen method and options, and correct it")
        self.cancel_button = PushButton(text="Cancel", enabled=False,
                                        tooltip="Stop the running estimate; the layers keep the last finished one")
        self.phase = Label(value="")
        self.progress_bar = ProgressBar(min=0, max=1, value=0, label="")
        self.status = Label(value=OPEN_A_FILE)
        self.view = ComboBox(label="Before / after", choices=[(w, k) for k, w in VIEWS.items()], value="after",
                             enabled=False, tooltip="Compare the corrected data with the original")
        self.frc_label = Label(value="")
        self.bin_spin = SpinBox(label=f"Likelihood of bin ({NO_BIN}: none)", min=NO_BIN, max=10**7, value=NO_BIN,
                                visible=False,
                                tooltip="SMSS methods: the log-likelihood over candidate shifts of this bin, "
                                        "shown as the layer '... likelihood (bin)' (its axes are the shifts in "
                                        f"nm, not sample positions); {NO_BIN} removes it")
        self.trace_button = PushButton(text="Show drift trace",
                                       tooltip="Show the dock with the drift per frame (nm) again, after it was closed")
        self.files = DriftFileActions(self)
        for label in (self.auto_reason, self.status, self.phase, self.frc_label):
            label.native.setWordWrap(True)
            label.native.setAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignTop)
            label.native.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)
        # labelled rows in small groups; the texts (reason, phase, status, FRC) span the whole width
        source = Container(widgets=[self.dataset, self.files.open_button], layout="horizontal", labels=False,
                           label=self.dataset.label)
        source.native.layout().setStretch(0, 1)  # the picker takes the width, the button its own
        top = Container(widgets=[source, self.method], labels=True)
        buttons = Container(widgets=[self.estimate_button, self.cancel_button], layout="horizontal", labels=False)
        checks = Container(widgets=[self.correct_z, self.live_preview, self.keep_previous, self.estimate_error],
                           labels=False)
        views = Container(widgets=[self.view, self.bin_spin], labels=True)
        super().__init__(widgets=[top, self.auto_reason, self.options_box, checks, buttons, self.phase,
                                  self.progress_bar, self.status, views, self.frc_label, self.trace_button,
                                  self.files.buttons], labels=False)
        for group in (source, top, buttons, checks, views, self.options_box, self.files.buttons):
            group.margins = (0, 0, 0, 0)

        self.runner = JobRunner(on_progress=self._on_progress)
        self.before_after = BeforeAfter(napari_viewer)
        self.trace = TraceDock(napari_viewer, title="Drift trace")
        self.debounce = QTimer()
        self.debounce.setSingleShot(True)
        self.debounce.setInterval(PREVIEW_DEBOUNCE_MS)
        self.debounce.timeout.connect(self._preview)

        self.method.changed.connect(self._method_changed)
        self.dataset.changed.connect(self._dataset_changed)
        self.estimate_button.changed.connect(self.estimate)
        self.cancel_button.changed.connect(self.cancel)
        self.view.changed.connect(self._show_view)
        self.bin_spin.changed.connect(self._show_likelihood)
        self.trace_button.changed.connect(self.trace.show)
        self._method_changed()
        self._dataset_changed()

    # ----------------------------------------------------------------- inputs
    @property
    def panel(self) -> OptionsPanel:
        """The options of the chosen method."""
        return self._panel_of(self.method.value)

    def _panel_of(self, method: str) -> OptionsPanel:
        if method not in self.panels:
            panel = OptionsPanel(method)
            panel.changed.connect(self._option_changed)
            self.panels[method] = panel
        return self.panels[method]

    def set_option(self, name: str, value: Any) -> None:
        """Enter a value in an option's control (unticks its auto), as a user would."""
        self.panel.set_option(name, value)

    def _method_changed(self, *_: Any) -> None:
        method = self.method.value
        self.options_box.clear()
        self.options_box.append(self.panel)
        self.auto_reason.visible = method == "auto"
        self._update_z_control()
        if self.correction is not None and not self.runner.busy:  # the last run's warnings (and fixes) stay
            self.set_status(*hint_text(f"{method_label(method)}: press Estimate to run it.", self.status_level,
                                       self._run_summary))

    def _dataset_changed(self, *_: Any) -> None:
        for panel in self.panels.values():
            panel.reset_used()
        self.auto_reason.value = AUTO_RULE
        self._update_z_control()
        try:
            dataset = self.dataset.current()
        except ValueError:
            if self.correction is None and not self.runner.busy:
                self.set_status(OPEN_A_FILE)
            return
        shown = self.correction.name if self.correction is not None else None
        if shown != dataset.name and (shown is not None or dataset.name in self._results):
            self._switch_result(dataset)
        if self.correction is None and not self.runner.busy:
            self.set_status(f"{len(dataset.table()):,} localizations: choose a method and press Estimate.")
        project_all_z(self.viewer, dataset.table())

    def _remember(self) -> None:
        """Keep what the widget shows of the current result, to show it again when its data set is chosen."""
        if self.correction is not None:
            self._results[self.correction.name] = ShownResult(
                self.correction, traces=list(self.traces), summary=self._run_summary, level=self._summary_level,
                frc=dict(self.frc), frc_cancelled=self._frc_cancelled, bin=int(self.bin_spin.value))

    def _switch_result(self, dataset: Any) -> None:
        """Another data set is chosen: show its last result (none when it has not been estimated), not the
        previous data set's, which is kept for when that one is chosen again."""
        self._remember()
        result = self._results.get(dataset.name)
        if not belongs_to(result, dataset):
            result = None
        self._display(result)

    def _update_z_control(self) -> None:
        try:
            has_z = self.dataset.current().table().has_z
        except ValueError:
            has_z = False
        method = self.method.value
        self.correct_z.visible = has_z
        self.correct_z.enabled = method == "auto" or can_estimate_z(method)
        self.correct_z.tooltip = ("3D data: estimate and subtract the axial drift too" if self.correct_z.enabled
                                  else f"{method_label(method)} estimates x and y only")

    def _option_changed(self, *_: Any) -> None:
        if self._showing_used or not self.live_preview.value or self.correction is None:
            return
        last = self._last_run
        if last is None or last[:2] != (self.dataset.value, self.method.value):
            return
        if self.runner.busy and self._run != last[:2]:
            return  # a run of another method or data set is going on: it is not replaced by a preview
        if last[2] > PREVIEW_MAX_SECONDS:
            self.set_status(*hint_text(f"Live preview waits for Estimate: the last run took {last[2]:.1f} s to the "
                                       f"corrected view (it re-runs by itself only under {PREVIEW_MAX_SECONDS:g} s).",
                                       self.status_level,
                                       self._run_summary))
            return
        self.debounce.start()

    def _preview(self) -> None:
        """Re-estimate with the changed options (a preview still running is replaced: cancelled, restarted)."""
        if self.live_preview.value:
            self.estimate(preview=True)

    # -------------------------------------------------------------- running
    def estimate(self, *_: Any, preview: bool = False) -> None:
        """Start an estimate of the chosen data set with the chosen method and options (a `preview` never
        estimates its own error)."""
        try:
            dataset = self.dataset.current()
            locs = dataset.table()
        except ValueError as exc:
            self.set_status(str(exc), level="error")
            return
        method, options, correct_z = self.method.value, self.panel.values(), bool(self.correct_z.value)
        quality = bool(self.estimate_error.value) and not preview
        truth = dataset.metadata.get(TRUTH_KEY)
        name = dataset.name
        job = self.job_with_frc(locs, lambda progress: correct_dataset(
            locs, name=name, method=method, options=options, correct_z=correct_z, truth=truth, progress=progress,
            quality=quality))
        self.start_job(job, f"Estimating with {method_label(method)}…", (name, method))

    def job_with_frc(self, locs: Any, correct: Any) -> Any:
        """A job for :meth:`start_job`: yields the correction of `locs` that ``correct(progress)`` makes, then the
        FRC resolution before (computed once per table) and after it."""
        cached = self._frc_before.get(id(locs))

        def job(progress):
            correction = correct(progress)
            yield correction
            before = cached[1] if cached else frc_resolution(locs, progress=progress, phase="FRC resolution, before")
            yield ("frc", locs, before, frc_resolution(correction.corrected, progress=progress,
                                                       phase="FRC resolution, after"))

        return job

    def start_job(self, job: Any, text: str, run: tuple[str, str]) -> None:
        from napari.utils import progress as napari_progress

        self.debounce.stop()
        self.run_warnings = []
        self._set_running(True)
        self.set_status(text)
        self._started = time.perf_counter()
        self._run = run
        if self._pbar is not None:  # a run replaced by this one (a live preview)
            self._pbar.close()
        self._pbar = napari_progress(total=0, desc=text)
        self.runner.start(job, on_yield=self._on_yield, on_warning=self._on_warning, on_error=self._on_error,
                          on_done=self._on_done, notify=lambda message: self.notices.is_new(run, message))

    def cancel(self, *_: Any) -> None:
        """Stop the running estimate at its next checkpoint; the widget is idle at once and the viewer keeps
        the layers of the last finished run."""
        self.debounce.stop()
        if self.runner.cancel() is None:
            return
        self._set_running(False)
        self.notices.forget()
        self.set_status("Cancelled; the layers show the last finished estimate.")
        if self.correction is not None and self.frc["after"] is None:  # not "…" (being computed) for ever
            self._frc_cancelled = True
            self.frc_label.value = FRC_CANCELLED
            set_level(self.frc_label, "info")
            self._show_view()

    def _set_running(self, running: bool) -> None:
        self.estimate_button.enabled = not running
        self.cancel_button.enabled = running
        self.files.set_running(running)
        if not running:
            self.phase.value = ""
            self.progress_bar.max, self.progress_bar.value = 1, 0
            if self._pbar is not None:
                self._pbar.close()
                self._pbar = None

    def _on_progress(self, done: int, total: int, phase: str) -> None:
        if not self.runner.busy:
            return
        phase = phase_in_words(self._run[1], phase)
        self.phase.value = in_widget_terms(phase)
        self.progress_bar.max = max(int(total), 1)
        self.progress_bar.value = min(int(done), self.progress_bar.max)
        pbar = self._pbar
        if pbar is not None:
            pbar.total = max(int(total), 1)
            pbar.n = min(int(done), pbar.total)
            pbar.set_description(phase)
            pbar.update(0)

    def _on_warning(self, message: str) -> None:
        self.run_warnings.append(message)
        self.set_status(f"Warning: {in_widget_terms(message)}", level="warning")

    def _on_error(self, exc: BaseException) -> None:
        self._set_running(False)
        self.notices.shown(self._run, [in_widget_terms(str(exc))])
        self.set_status(f"Estimation failed: {in_widget_terms(str(exc))}", level="error")

    def _on_done(self) -> None:
        self._set_running(False)
        self.progress_bar.value = self.progress_bar.max  # finished: a full bar

    def _on_yield(self, value: Any) -> None:
        if isinstance(value, Correction):
            waited = time.perf_counter() - self._started  # what the live preview's rule goes by
            self._last_run = (*self._run, waited)
            self.show_correction(value, waited_s=waited)
        elif isinstance(value, tuple) and value and value[0] == "frc":
            _, locs, before, after = value
            self._frc_before[id(locs)] = (locs, before)
            if self.correction is not None and self.correction.locs is locs:
                self.show_frc(before, after)
                self._show_view()
            elif (kept := self._results.get(self._run[0])) is not None and kept.correction.locs is locs:
                kept.frc, kept.frc_cancelled = {"before": before, "after": after}, False  # another data set is shown

    def show_frc(self, before: FrcResolution | None, after: FrcResolution | None) -> None:
        """Show the FRC resolution before and after the correction (None: still being computed); a worse one
        after is a warning, and *Save corrected…* says so."""
        self.frc = {"before": before, "after": after}
        self._frc_cancelled = False
        warning = frc_warning(before, after)
        self.frc_label.value = frc_text(before, after) + (f"\n{warning}" if warning else "")
        set_level(self.frc_label, "warning" if warning else "info")
        self.files.frc_checked(warning)

    # -------------------------------------------------------------- results
    def show_correction(self, correction: Correction, *, waited_s: float | None = None) -> None:
        """Put a finished correction into the viewer: its layers (updated in place, stale diagnostics removed),
        the trace, the used option values, the status with every warning, the before/after view.  The data set
        it corrected is chosen again in *Localizations* when another one was chosen while it ran.  `waited_s`:
        seconds from Estimate to the corrected view, in the status where it is more than the estimate's own."""
        owner = correction.name
        if self.dataset.value != owner and owner in self.dataset.choices:
            self.dataset.value = owner  # the result is shown with its own data set, not the one chosen meanwhile
        self.correction = correction
        keep = set(correction.layer_names)
        surfaces = getattr(correction.result.diagnostics, "likelihood_surfaces", None)
        if surfaces is not None and len(surfaces) and self.bin_spin.value != NO_BIN:
            keep.add(self._likelihood_name())
        remove_owned(self.viewer, owner, keep=keep)
        for layer_data in correction.layers:
            update_or_add(self.viewer, layer_data, owner=owner)
        project_all_z(self.viewer, correction.corrected)
        series = drift_series(correction.result, truth=correction.truth,
                              label=method_short(correction.method) if correction.method != "file" else "from file")
        traces = ([series] + self.traces[: MAX_TRACES - 1]) if self.keep_previous.value else [series]
        self.notices.notify(self._run, [in_widget_terms(m) for m in correction.warnings])
        warnings = run_warnings(correction, self.run_warnings)
        summary = run_summary(correction, traces[0], warnings, waited_s=waited_s)
        self.notices.shown(self._run, warnings)
        self._display(ShownResult(correction, traces=traces, summary=summary,
                                  level="warning" if warnings else "info", bin=int(self.bin_spin.value)))

    def _display(self, result: ShownResult | None) -> None:
        """Show `result`, or no result (:func:`~smlm_drift._widgets.drift_results.display_result`)."""
        display_result(self, result)

    def set_status(self, text: str, level: str = "info") -> None:
        self.status_level = level
        show_status(self.status, text, level)

    def _show_view(self, *_: Any) -> None:
        if self.correction is None:
            return
        name = self.correction.name
        try:
            before = list(self.dataset.current().layers) if self.dataset.value == name else []
        except ValueError:
            before = []
        after = [layer for layer in self.viewer.layers if layer.name in self.correction.layer_names[:2]]
        frc = FRC_CANCELLED if self._frc_cancelled else frc_text(self.frc["before"], self.frc["after"])
        text = frc if self.view.value == "side by side" else ""
        self.before_after.show(self.view.value, before=before, after=after, text=text)

    def _likelihood_name(self) -> str:
        return f"{self.correction.name} likelihood (bin)"

    def _show_likelihood(self, *chosen: Any) -> None:
        """SMSS results: the log-likelihood surface over candidate shifts of the chosen bin, as an Image, in the
        viewer only while a bin is chosen (``NO_BIN`` in the spin box removes it).  A diagnostic whose axes are
        shifts in nm around zero, not the sample's positions: napari fits its view (home, and after a run) to
        every layer, hidden ones too, so a surface added with each run pulled the view of data far from the
        origin into a corner.  Shown when the user chooses a bin (`chosen`: the spin box's new value); updated
        after a run without changing its visibility or the selection."""
        if self.correction is None:
            return
        diagnostics = self.correction.result.diagnostics
        surfaces, grid = getattr(diagnostics, "likelihood_surfaces", None), getattr(diagnostics, "grid", None)
        if surfaces is None or grid is None or len(surfaces) == 0:
            return
        if self.bin_spin.value == NO_BIN:
            remove_owned(self.viewer, self.correction.name,
                         keep=[layer.name for layer in self.viewer.layers if layer.name != self._likelihood_name()])
            return
        k = min(int(self.bin_spin.value), len(surfaces) - 1)
        layer = likelihood_layer_data(surfaces[k], step_nm=grid.pixel_nm, name=self._likelihood_name())
        layer[1]["metadata"] = {"bin": k}
        selected = set(self.viewer.layers.selection)
        shown = update_or_add(self.viewer, layer, owner=self.correction.name)
        if chosen:
            shown.visible = True
        else:
            self.viewer.layers.selection = selected & set(self.viewer.layers)
