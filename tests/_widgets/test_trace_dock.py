"""Item 7: the drift-trace dock comes back after being closed (button and Window menu), follows napari's theme,
draws the truth dashed in each axis's colour with the RMSE in the title, and can keep the previous trace."""

from matplotlib.colors import to_hex
from widget_harness import drift_widget, open_file, press, run_estimate

from smlm_drift import drift_rmse_nm
from smlm_drift._widgets.drift_plot import AXIS_COLOURS, plot_colours
from smlm_drift._widgets.trace_dock import WINDOW_MENU_TEXT, _camera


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
    assert "earlier: DCC x" in labels and "SMSS-Bayes x" in labels


def _legend_rows(ax):
    """The legend of `ax` as the user reads it: row by row from the top, left to right (empty cells left out)."""
    ax.figure.canvas.draw()
    rows: dict[float, list] = {}
    for text in ax.get_legend().get_texts():
        if text.get_text():
            box = text.get_window_extent()
            rows.setdefault(round(box.y0), []).append((box.x0, text.get_text()))
    return [[label for _, label in sorted(row)] for _, row in sorted(rows.items(), reverse=True)]


def test_the_legend_reads_x_y_z_each_estimate_before_its_band_and_the_truth(make_napari_viewer, qtbot, sim3d_file):
    """A row per axis, in the order x, y (z under its own axes): the estimate, its ±1 std band, the truth, then
    the earlier trace, which is told apart from the current one even when both are of the same method (a live
    preview against the run before it)."""
    viewer = make_napari_viewer()
    open_file(viewer, sim3d_file["locs"])  # with its truth
    widget = drift_widget(viewer, qtbot)
    widget.keep_previous.value = True
    run_estimate(qtbot, widget, "smss-bayes")
    run_estimate(qtbot, widget, max_iter=3)  # the same method again, with another option
    assert widget.trace.series[0].lower_nm is not None  # a band to name
    xy, z = widget.trace.plot.figure.axes
    name = "SMSS-Bayes"
    assert _legend_rows(xy) == [[f"{name} {a}", f"{a} ±1 std", f"truth {a}", f"earlier: {name} {a}"] for a in "xy"]
    assert _legend_rows(z) == [[f"{name} z", "z ±1 std", "truth z", f"earlier: {name} z"]]
    assert xy.get_title(loc="left").startswith(name) and f"| earlier: {name}" in xy.get_title(loc="left")


def _bump_result_and_plot(qtbot):
    """A plss-tracks result with a 40 nm stage bump at frame 60, and an empty drift plot."""
    import numpy as np

    from smlm_drift import DriftResult
    from smlm_drift._widgets.drift_plot import DriftPlot

    frames = np.arange(100)
    jump = np.where(frames >= 60, 40.0, 0.0)
    est = DriftResult(frames=frames, drift_nm=np.column_stack([jump, -jump]), method="plss-tracks",
                      parameters={"stage_bumps": [{"frame": 60, "size_nm": 56.6}]})
    plot = DriftPlot()
    qtbot.addWidget(plot)
    return est, plot


def test_several_earlier_traces_are_numbered_and_stage_bumps_have_their_own_row(qtbot):
    from smlm_drift._napari.results import drift_series

    est, plot = _bump_result_and_plot(qtbot)
    plot.show_series([drift_series(est, label="PLSS tracks")] * 4)  # a fourth line style too
    assert _legend_rows(plot.figure.axes[0]) == [
        [f"{who}PLSS tracks {a}" for who in ("", "earlier 1: ", "earlier 2: ", "earlier 3: ")] for a in "xy"
    ] + [["stage bump"]]


def test_the_stage_bumps_are_drawn_where_the_trace_jumps(qtbot):
    from smlm_drift._napari.results import drift_series

    est, plot = _bump_result_and_plot(qtbot)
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
    assert height_px / _camera(viewer).zoom >= 0.99 * span[0]
    assert width_px / _camera(viewer).zoom >= 0.99 * span[1]


def test_a_view_the_user_zoomed_into_stays_when_the_dock_opens(make_napari_viewer, qtbot, sim_file):
    """The first Estimate opens the dock: a region the user zoomed into stays in view (it jumped back to the
    whole field)."""
    import numpy as np

    viewer = make_napari_viewer(show=True)
    open_file(viewer, sim_file["locs"])
    viewer.reset_view()
    camera = _camera(viewer)
    camera.center = (1200.0, 1300.0)
    camera.zoom = camera.zoom * 6
    zoomed = (tuple(camera.center), camera.zoom)
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    qtbot.wait(200)  # the dock laid out, any queued re-fit done
    assert widget.trace.is_docked
    np.testing.assert_allclose(camera.center[-2:], zoomed[0][-2:])
    assert camera.zoom == zoomed[1]
