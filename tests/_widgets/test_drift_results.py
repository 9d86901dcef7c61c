"""Two data sets open: the Drift correction widget shows the result of the data set chosen in *Localizations*
(status, FRC line, trace, before / after, *Save*), none for one not estimated yet, and each one's own again
when it is chosen again."""

from __future__ import annotations

import numpy as np
import pytest
from widget_harness import add_table, drift_widget, press, run_estimate, shown, wait_idle


@pytest.fixture
def two_channels(make_napari_viewer, small_sim):
    viewer = make_napari_viewer()
    a = small_sim.locs.take(np.arange(0, len(small_sim.locs), 2))
    b = small_sim.locs.take(np.arange(1, len(small_sim.locs), 2)[:2000])
    add_table(viewer, a, "channel A")
    add_table(viewer, b, "channel B")
    return viewer, a, b


def test_another_data_set_chosen_shows_no_result_of_the_first(two_channels, qtbot):
    viewer, a, b = two_channels
    widget = drift_widget(viewer, qtbot)
    widget.dataset.value = "channel A"
    run_estimate(qtbot, widget, "rcc")
    summary, frc = widget.status.value, widget.frc_label.value
    assert "Cross-correlation" in summary and "before" in frc and "…" not in frc

    widget.dataset.value = "channel B"
    assert widget.correction is None
    assert widget.status.value == f"{len(b):,} localizations: choose a method and press Estimate."
    assert widget.frc_label.value == "" and widget.trace.series == []
    assert not widget.view.enabled and not widget.files.save_button.enabled
    assert not widget.files.save_trace_button.enabled
    assert widget.progress_bar.value == 0  # not the other data set's finished bar
    widget.view.value = "before"  # does nothing to A's layers: the view is of no result
    assert viewer.layers["channel A corrected render"].visible

    widget.dataset.value = "channel A"
    assert widget.correction is not None and widget.correction.name == "channel A"
    assert widget.status.value == summary and widget.frc_label.value == frc
    assert widget.view.enabled and widget.files.save_button.enabled
    assert widget.trace.series and widget.trace.series[0].label == "RCC"


def test_each_data_set_gets_back_its_own_result(two_channels, qtbot):
    viewer, a, b = two_channels
    widget = drift_widget(viewer, qtbot)
    widget.dataset.value = "channel A"
    run_estimate(qtbot, widget, "rcc")
    widget.dataset.value = "channel B"
    run_estimate(qtbot, widget, "rcc")
    assert widget.correction.name == "channel B" and widget.correction.locs is viewer.layers["channel B"].metadata[
        "smlm_drift_table"]
    assert widget.trace.plot.title.endswith("· channel B")  # the plot says whose trace it draws
    widget.dataset.value = "channel A"
    assert widget.correction.name == "channel A" and len(widget.correction.locs) == len(a)
    assert widget.trace.plot.title == "RCC · channel A"
    widget.view.value = "before"
    assert viewer.layers["channel A render"].visible and not viewer.layers["channel A corrected render"].visible
    assert viewer.layers["channel B corrected render"].visible  # the other data set's layers are left alone


def test_a_run_ends_with_its_own_data_set_chosen(two_channels, qtbot):
    """A data set chosen while another one's estimate runs: the result comes with its own data set chosen,
    not under the other's name."""
    viewer, a, b = two_channels
    widget = drift_widget(viewer, qtbot)
    widget.dataset.value = "channel A"
    widget.method.value = "rcc"
    press(widget.estimate_button)
    widget.dataset.value = "channel B"  # before the worker's result can reach the GUI thread
    wait_idle(qtbot, widget)
    assert widget.correction is not None and widget.correction.name == "channel A"
    assert widget.dataset.value == "channel A"
    assert "…" not in widget.frc_label.value and widget.frc["after"] is not None
    assert shown(widget.view) and widget.view.enabled
