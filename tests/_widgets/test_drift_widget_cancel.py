"""Item 3: the phase in the progress text with a bar per phase, and a Cancel that cancels in every phase.

The run is held at a checkpoint of the chosen phase (after that checkpoint was reported, so the widget
shows it); Cancel is pressed while the worker is held inside the estimator; then the worker is released.
Measured, not timed: the widget is idle the moment Cancel is pressed (while the estimator is still busy), and
the run stops at the very next checkpoint (exactly one checkpoint after Cancel, and it raised), yielding
nothing, leaving the viewer's layers as they were.
"""

import threading

import pytest
from widget_harness import drift_widget, open_file, press, wait_idle

import smlm_drift._widgets.drift_widget as drift_widget_module

CANCEL_PHASES = [
    ("rcc", "rendering segments"),
    ("rcc", "correlating segment pairs"),
    ("dcc", "rendering segments"),
    ("mcc", "correlating segment pairs"),
    ("plss", "linking and identification"),
    ("plss-tracks", "first pass: rcc: correlating segment pairs"),
    ("plss-tracks", "round 1 of 10: grouping tracks and sites"),
    ("smss1d", "iteration 2 of 10"),
    ("smss2d", "first pass: rcc: rendering segments"),
    ("smss-bayes", "first pass: rcc: correlating segment pairs"),
    ("smss-bayes", "links, bins and blinking events"),
    ("smss-bayes", "EM iteration 2 of 4: reference density"),
    ("smss-bayes", "EM iteration 2 of 4: emissions"),
    ("smss-bayes", "EM iteration 2 of 4: forward-backward"),
]


class Gate:
    """Holds the worker at the first checkpoint whose phase contains `phase`, after reporting it."""

    def __init__(self, phase):
        self.phase = phase
        self.reached = threading.Event()
        self.release = threading.Event()
        self.totals = []

    def wrap(self, real):
        def gated(locs, *, progress, **kwargs):
            def held(done, total, phase=""):
                progress(done, total, phase)
                if self.phase in phase and not self.reached.is_set():
                    self.totals.append(total)
                    self.reached.set()
                    self.release.wait(30)

            return real(locs, progress=held, **kwargs)

        return gated


def _held_run(make_napari_viewer, qtbot, sim_file, monkeypatch, method, phase):
    """Open the simulation, press Estimate with `method`, and hold the worker in `phase`."""
    gate = Gate(phase)
    monkeypatch.setattr(drift_widget_module, "correct_dataset", gate.wrap(drift_widget_module.correct_dataset))
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    widget.method.value = method
    press(widget.estimate_button)
    return viewer, widget, gate


@pytest.mark.parametrize("method, phase", CANCEL_PHASES)
def test_cancel_in_every_phase_stops_at_the_next_checkpoint(make_napari_viewer, qtbot, sim_file, monkeypatch,
                                                            method, phase):
    viewer, widget, gate = _held_run(make_napari_viewer, qtbot, sim_file, monkeypatch, method, phase)
    layers = [(layer.name, id(layer)) for layer in viewer.layers]
    try:
        qtbot.waitUntil(gate.reached.is_set, timeout=60_000)
        # the phase is in the progress text, with a determinate bar for it
        qtbot.waitUntil(lambda: phase in widget.phase.value, timeout=10_000)
        assert widget.progress_bar.max == max(gate.totals[0], 1)
        assert widget.cancel_button.enabled and not widget.estimate_button.enabled
        press(widget.cancel_button)
        # idle at once, while the worker is still held inside the estimator
        assert widget.estimate_button.enabled and not widget.cancel_button.enabled
        assert widget.runner.alive and not widget.runner.busy
        assert "Cancelled" in widget.status.value and widget.phase.value == ""
    finally:
        gate.release.set()
    wait_idle(qtbot, widget)
    record = widget.runner.cancels[-1]
    assert phase in record.phase_at_cancel
    assert record.checkpoints_after_cancel == 1 and record.stopped_in is not None  # stopped at the next one
    assert widget.correction is None  # nothing of the cancelled run reached the viewer
    assert [(layer.name, id(layer)) for layer in viewer.layers] == layers


def test_a_new_estimate_after_cancel_runs_normally(make_napari_viewer, qtbot, sim_file, monkeypatch):
    viewer, widget, gate = _held_run(make_napari_viewer, qtbot, sim_file, monkeypatch, "rcc",
                                     "correlating segment pairs")
    qtbot.waitUntil(gate.reached.is_set, timeout=60_000)
    press(widget.cancel_button)
    press(widget.estimate_button)  # the next run starts while the cancelled worker is still held
    gate.release.set()
    wait_idle(qtbot, widget)
    assert widget.correction is not None and widget.correction.method == "rcc"
    assert widget.runner.cancels[-1].checkpoints_after_cancel == 1
    assert f"{widget.dataset.value} corrected" in viewer.layers


def test_phase_text_names_the_method_for_phases_without_it(make_napari_viewer, qtbot, sim_file, monkeypatch):
    viewer, widget, gate = _held_run(make_napari_viewer, qtbot, sim_file, monkeypatch, "rcc", "rendering segments")
    try:
        qtbot.waitUntil(gate.reached.is_set, timeout=60_000)
        qtbot.waitUntil(lambda: "rendering segments" in widget.phase.value, timeout=10_000)
        assert widget.phase.value == "RCC: rendering segments"
    finally:
        gate.release.set()
    wait_idle(qtbot, widget)


def test_cancel_while_the_frc_is_computed_says_it_was_not(make_napari_viewer, qtbot, sim_file, monkeypatch):
    """Cancel after the correction was shown, during the FRC: the correction stays (it finished), and the FRC line
    and side by side's overlay say the FRC was not computed (before: "before …, after …", being computed, for
    ever)."""
    gate = Gate("FRC resolution, after")
    real = drift_widget_module.frc_resolution

    def held_frc(locs, *, progress=None, phase="FRC resolution"):
        return gate.wrap(lambda locs, *, progress, **kwargs: real(locs, progress=progress, **kwargs))(
            locs, progress=progress, phase=phase)

    monkeypatch.setattr(drift_widget_module, "frc_resolution", held_frc)
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    widget.method.value = "rcc"
    press(widget.estimate_button)
    try:
        qtbot.waitUntil(gate.reached.is_set, timeout=60_000)
        qtbot.waitUntil(lambda: widget.correction is not None, timeout=10_000)
        assert "…" in widget.frc_label.value
        press(widget.cancel_button)
    finally:
        gate.release.set()
    wait_idle(qtbot, widget)
    assert widget.frc_label.value == drift_widget_module.FRC_CANCELLED
    assert widget.correction is not None and "sim_locs corrected" in viewer.layers
    widget.view.value = "side by side"
    text = viewer.canvas.overlays.text.text
    assert "…" not in text and "not computed (cancelled)" in text
    press(widget.estimate_button)  # a new run computes it again
    wait_idle(qtbot, widget)
    assert widget.frc["after"] is not None and "…" not in widget.frc_label.value
    assert "not computed" not in viewer.canvas.overlays.text.text
