"""The results the Drift correction widget holds per data set: with two data sets open, the status, FRC line,
trace, before / after view and *Save* buttons show the result of the data set chosen in *Localizations*, or
none (a data set not estimated yet), and the other data set's result comes back when it is chosen again."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from smlm_drift._napari.correction import Correction, FrcResolution
from smlm_drift.estimators import METHODS

__all__ = ["ShownResult", "belongs_to", "display_result"]


@dataclass
class ShownResult:
    """What the widget showed of one data set's last finished run.

    Attributes
    ----------
    correction : Correction
        The run's correction (its ``name`` is the data set's).
    traces : list
        The drift series in the plot (current run first).
    summary, level : str
        The status of the finished run and its level (``"info"`` or ``"warning"``).
    frc : dict
        The FRC resolution ``"before"`` and ``"after"`` (None: not known yet).
    frc_cancelled : bool
        Cancel stopped the run while it computed the FRC.
    bin : int
        The likelihood-of-bin spin box's value.
    """

    correction: Correction
    traces: list = field(default_factory=list)
    summary: str = ""
    level: str = "info"
    frc: dict[str, FrcResolution | None] = field(default_factory=lambda: {"before": None, "after": None})
    frc_cancelled: bool = False
    bin: int = -1


def belongs_to(result: ShownResult | None, dataset: Any) -> bool:
    """Whether `result` is a result of `dataset` as it is now: its name and the very table it corrected (a data
    set reopened under the same name, or with points moved since, has no result yet)."""
    if result is None or result.correction.name != dataset.name:
        return False
    try:
        return dataset.table() is result.correction.locs
    except ValueError:
        return False


def display_result(widget: Any, result: ShownResult | None) -> None:
    """Show `result` in the Drift correction `widget`: its trace, the used option values, the likelihood spin box,
    the *Save* buttons, the FRC line, the before / after view and the status; or no result (None: the data set
    chosen has not been estimated yet), with those emptied or disabled."""
    from smlm_drift._widgets.drift_widget import FRC_CANCELLED

    widget.correction = correction = result.correction if result is not None else None
    widget.traces = list(result.traces) if result is not None else []
    widget._run_summary, widget._summary_level = (result.summary, result.level) if result is not None else ("", "info")
    if correction is None:
        widget.trace.series, widget.trace.subject = [], ""
        if widget.trace.plot is not None:
            widget.trace.plot.show_series([])
        widget.bin_spin.visible = widget.view.enabled = False
        widget.files.result_ready(None)
        widget.frc, widget._frc_cancelled, widget.frc_label.value = {"before": None, "after": None}, False, ""
        widget.before_after.reset()
        if not widget.runner.busy:
            widget.progress_bar.max, widget.progress_bar.value = 1, 0  # no run of this data set yet: not "100%"
        return
    if correction.method in METHODS:
        widget._showing_used = True  # the controls change to show the used values: not a user's change
        try:
            widget._panel_of(correction.method).show_used(dict(correction.result.parameters))
        finally:
            widget._showing_used = False
    surfaces = getattr(correction.result.diagnostics, "likelihood_surfaces", None)
    has_surfaces = surfaces is not None and len(surfaces) > 0
    widget.bin_spin.visible = has_surfaces
    if has_surfaces:
        widget.bin_spin.max = len(surfaces) - 1
        with widget.bin_spin.changed.blocked():
            widget.bin_spin.value = min(result.bin, len(surfaces) - 1)
        widget._show_likelihood()
    for note in correction.notes:
        if note.startswith("Auto chose"):
            widget.auto_reason.value = note
    widget.trace.plot_series(widget.traces, subject=correction.name)
    widget.files.result_ready(correction)
    widget.show_frc(result.frc["before"], result.frc["after"])
    computing = widget.runner.busy and widget._run[0] == correction.name
    if result.frc_cancelled or (result.frc["after"] is None and not computing):
        widget._frc_cancelled, widget.frc_label.value = True, FRC_CANCELLED  # Cancel stopped its FRC
    widget.view.enabled = True
    widget._show_view()
    widget.set_status(result.summary, level=result.level)
