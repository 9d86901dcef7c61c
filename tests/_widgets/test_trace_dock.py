"""Item 7: the drift-trace dock comes back after being closed (button and Window menu), follows napari's theme,
draws the truth dashed in each axis's colour with the RMSE in the title, and can keep the previous trace."""

from matplotlib.colors import to_hex
from widget_harness import drift_widget, open_file, press, run_estimate

from smlm_drift import drift_rmse_nm
from smlm_drift._widgets.drift_plot import AXIS_COLOURS, plot_colours
from smlm_drift._widgets.trace_dock import WINDOW_MENU_TEXT


def _menu_action(viewer):
    return next(a for a in viewer.window.window_menu.actions() if a.text() == WINDOW_MENU_TEXT)


def test_closed_dock_comes_back_from_the_button_and_the_window_menu(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    trace = widget.trace
    assert trace.is_docked and trace.plot.series
    trace.dock.destroyOnClose()  # what the dock's close button (x) does
    assert not trace.is_docked
    press(widget.trace_button)
    assert trace.is_docked and trace.plot.series[0].label == "RCC"  # nothing was lost
    trace.dock.destroyOnClose()
    _menu_action(viewer).trigger()
    assert trace.is_docked and len(trace.plot.figure.axes[0].lines) >= 2


def test_plot_follows_napari_theme(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    figure = widget.trace.plot.figure
    viewer.theme = "dark"
    dark = plot_colours("dark")["background"]
    assert to_hex(figure.get_facecolor()) == dark and to_hex(figure.axes[0].get_facecolor()) == dark
    assert dark != "#ffffff"
    viewer.theme = "light"
    light = plot_colours("light")["background"]
    assert to_hex(widget.trace.plot.figure.get_facecolor()) == light != dark
    text = plot_colours("light")["text"]
    assert to_hex(widget.trace.plot.figure.axes[0].xaxis.label.get_color()) == text


def test_truth_dashed_in_each_axis_colour_and_rmse_in_the_title(make_napari_viewer, qtbot, sim_file, small_sim):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])  # the simulation's truth travels with the file
    widget = drift_widget(viewer, qtbot)
    correction = run_estimate(qtbot, widget, "smss-bayes")
    ax = widget.trace.plot.figure.axes[0]
    lines = {line.get_label(): line for line in ax.lines}
    for axis in ("x", "y"):
        truth, estimate = lines[f"truth {axis}"], lines[f"SMSS-Bayes {axis}"]
        assert truth.get_linestyle() == "--" and estimate.get_linestyle() == "-"
        assert to_hex(truth.get_color()) == to_hex(estimate.get_color()) == AXIS_COLOURS[axis]
    assert to_hex(lines["truth x"].get_color()) != to_hex(lines["truth y"].get_color())
    rmse = drift_rmse_nm(correction.result, small_sim.truth.drift)
    assert f"RMSE vs truth {rmse:.2f} nm" in ax.get_title(loc="left")
    assert f"RMSE vs truth {rmse:.2f} nm" in widget.status.value


def test_keep_previous_trace_for_comparison(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    run_estimate(qtbot, widget, "dcc")
    assert [s.label for s in widget.trace.series] == ["DCC"]  # each run replaces the last by default
    widget.keep_previous.value = True
    run_estimate(qtbot, widget, "smss-bayes")
    assert [s.label for s in widget.trace.series] == ["SMSS-Bayes", "DCC"]
    title = widget.trace.plot.figure.axes[0].get_title(loc="left")
    assert title.startswith("SMSS-Bayes") and "earlier: DCC" in title
    labels = [line.get_label() for line in widget.trace.plot.figure.axes[0].lines]
    assert "DCC x" in labels and "SMSS-Bayes x" in labels


def test_the_stage_bumps_are_drawn_where_the_trace_jumps(qtbot):
    import numpy as np

    from smlm_drift import DriftResult
    from smlm_drift._napari.results import drift_series
    from smlm_drift._widgets.drift_plot import DriftPlot

    frames = np.arange(100)
    jump = np.where(frames >= 60, 40.0, 0.0)
    est = DriftResult(frames=frames, drift_nm=np.column_stack([jump, -jump]), method="plss-tracks",
                      parameters={"stage_bumps": [{"frame": 60, "size_nm": 56.6}]})
    plot = DriftPlot()
    qtbot.addWidget(plot)
    plot.show_series([drift_series(est)])
    marks = [line for line in plot.figure.axes[0].lines if line.get_label() == "stage bump"]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [60, 60]
    plot.show_series([drift_series(est.replace(parameters={}))])
    assert not [line for line in plot.figure.axes[0].lines if line.get_label() == "stage bump"]


def test_the_canvas_is_refitted_when_the_dock_opens(make_napari_viewer, qtbot, sim_file):
    """The bottom dock takes its height from the canvas; afterwards the whole field is still in view."""
    import numpy as np

    viewer = make_napari_viewer(show=True)
    open_file(viewer, sim_file["locs"])
    viewer.reset_view()
    widget = drift_widget(viewer, qtbot)
    canvas = viewer.window._qt_viewer.canvas
    before = tuple(canvas.size)
    run_estimate(qtbot, widget, "rcc")
    qtbot.waitUntil(lambda: tuple(canvas.size) != before, timeout=5000)
    qtbot.wait(100)  # the queued re-fit
    height_px, width_px = canvas.size
    extent = np.asarray(viewer.layers.extent.world)[:, -2:]  # (min, max) of y and x, nm
    span = extent[1] - extent[0]
    assert height_px < before[0]  # the dock took its height from the canvas
    assert height_px / viewer.camera.zoom >= 0.99 * span[0]
    assert width_px / viewer.camera.zoom >= 0.99 * span[1]
