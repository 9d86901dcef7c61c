"""Compare methods (items 1 and 8): typed options per method, Compare not clickable mid-run, a header that is
not cut, rows as each method finishes, RMSE against the truth and FRC resolution."""

import pytest
from widget_harness import open_file, press

from smlm_drift import drift_rmse_nm
from smlm_drift._widgets.compare_widget import COLUMNS, CompareMethodsWidget
from smlm_drift.estimators import METHODS, estimate_drift


@pytest.fixture
def compare(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = CompareMethodsWidget(viewer)
    qtbot.addWidget(widget.native)
    return viewer, widget


def test_compare_table_traces_and_rmse_against_the_truth(compare, qtbot, small_sim):
    viewer, widget = compare
    widget.set_checked(["dcc", "rcc"])
    widget.tune.value = "rcc"
    widget.panel("rcc").set_option("segment_frames", 200)  # a typed control of that method
    press(widget.compare_button)
    assert not widget.compare_button.enabled and widget.cancel_button.enabled  # not clickable mid-run
    widget.compare()  # a second start while running does nothing
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=90_000)
    assert widget.compare_button.enabled and len(widget.results) == 2 == len(widget.rows)
    methods = [r.method for r in widget.results]
    assert sorted(methods) == ["dcc", "rcc"]
    rcc = widget.results[methods.index("rcc")]
    assert rcc.parameters["segment_frames"] == 200
    for row, result in zip(widget.rows, widget.results):
        assert float(row[2]) == pytest.approx(drift_rmse_nm(result, small_sim.truth.drift), abs=0.01)
        assert row[3].endswith(" nm") and float(row[3].split()[0]) > 0  # FRC resolution
    locs = widget.dataset.current().table()
    assert estimate_drift(locs, method="rcc", segment_frames=200).drift_nm == pytest.approx(rcc.drift_nm)
    assert len(widget.plot.series) == 2 and "Compared 2" in widget.status.value


def _compare_shown(widget, qtbot, *, height: int) -> None:
    """Compare the checked methods in the widget shown 420 px wide and `height` px high; wait for the end."""
    widget.native.resize(420, height)
    widget.native.show()
    qtbot.waitExposed(widget.native)
    press(widget.compare_button)
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=90_000)


def test_header_is_not_cut(compare, qtbot):
    viewer, widget = compare
    widget.set_checked(["rcc"])
    widget.with_frc.value = False
    _compare_shown(widget, qtbot, height=900)
    header = widget.table.native.horizontalHeader()
    metrics = header.fontMetrics()
    for column, text in enumerate(COLUMNS):
        assert header.sectionSize(column) >= metrics.horizontalAdvance(text), text
    assert widget.rows[0][3] == "-"  # FRC not asked for


def test_cancel_compare_keeps_the_finished_rows(compare, qtbot, monkeypatch):
    import threading

    import smlm_drift.estimators as estimators

    viewer, widget = compare
    widget.set_checked(["dcc", "rcc"])
    widget.with_frc.value = False
    reached, release = threading.Event(), threading.Event()
    real = estimators.estimate_drift

    def held(locs, *, method, progress, **options):
        if method == "dcc":  # the second method (rcc runs first): hold it until Cancel was pressed
            reached.set()
            release.wait(30)
        return real(locs, method=method, progress=progress, **options)

    monkeypatch.setattr(estimators, "estimate_drift", held)
    press(widget.compare_button)
    try:
        qtbot.waitUntil(reached.is_set, timeout=60_000)
        qtbot.waitUntil(lambda: len(widget.rows) == 1, timeout=10_000)
        press(widget.cancel_button)
        assert widget.compare_button.enabled and "Cancelled after 1" in widget.status.value
    finally:
        release.set()
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=60_000)
    assert len(widget.rows) == 1 and widget.runner.cancels[-1].checkpoints_after_cancel == 1


def _fake_estimates(monkeypatch, truth, *, wide="plss"):
    """estimate_drift returning the truth plus a small error of its own per method at once, the method `wide`
    with a ±223 nm std (PLSS on the thesis sample)."""
    import numpy as np

    import smlm_drift.estimators as estimators
    from smlm_drift.drift import DriftResult

    def fake(locs, *, method, progress, **options):
        n = sorted(METHODS).index(method)
        rng = np.random.default_rng(n)
        drift = truth.drift_nm + rng.normal(0, 2 + n, truth.drift_nm.shape).cumsum(0) * 0.1
        std = np.full_like(drift, 223.0 if method == wide else 3.0)
        return DriftResult(frames=truth.frames, drift_nm=drift, axes=truth.axes, std_nm=std, method=method)

    monkeypatch.setattr(estimators, "estimate_drift", fake)


def test_compared_methods_are_drawn_alike_distinct_and_legible(compare, qtbot, monkeypatch, small_sim):
    """Every method of the list drawn alike (no "current" one with its band and truth), each in a style of its
    own; the y-range follows the traces and the truth, not a wide band; the RMSEs in a legend outside the
    axes; no text cut at the plot's edge."""
    import numpy as np
    from matplotlib.text import Text

    viewer, widget = compare
    _fake_estimates(monkeypatch, small_sim.truth.drift)
    methods = list(widget.checks)
    assert len(methods) == 8
    widget.set_checked(methods)
    widget.with_frc.value = False
    _compare_shown(widget, qtbot, height=1000)
    assert len(widget.rows) == len(methods)
    plot = widget.plot
    plot.canvas.draw()
    renderer = plot.canvas.get_renderer()
    axes = plot.figure.axes
    for ax in axes:
        lines = ax.get_lines()
        traces = [line for line in lines if line.get_linestyle() != "--"]
        assert len(traces) == len(methods)  # one line per method on each axes, the truth once
        assert len({(line.get_linewidth(), line.get_alpha()) for line in traces}) == 1  # drawn alike
        assert len({(line.get_color(), str(line.get_linestyle())) for line in traces}) == len(methods)
        values = np.concatenate([np.asarray(line.get_ydata(), float) for line in lines])
        span = np.ptp(values)
        low, high = ax.get_ylim()
        # the range of the lines (traces and truth), not of PLSS's ±223 nm band
        assert values.min() - 0.1 * span <= low <= values.min() and values.max() <= high <= values.max() + 0.1 * span
    legend = plot.figure.legends[0] if plot.figure.legends else axes[0].get_legend()
    box = legend.get_window_extent(renderer)
    for ax in axes:  # the legend covers no axes
        assert not box.overlaps(ax.get_window_extent(renderer))
    texts = [t.get_text() for t in legend.get_texts()]
    for row in widget.rows:  # each method's RMSE in its legend label
        assert any(t.startswith(row[0]) and row[2] in t for t in texts), (row, texts)
    figure_box = plot.figure.bbox
    for text in plot.figure.findobj(Text):
        if text.get_visible() and text.get_text().strip():
            extent = text.get_window_extent(renderer)
            assert extent.x0 >= figure_box.x0 - 1 and extent.x1 <= figure_box.x1 + 1, text.get_text()


def test_the_status_says_whose_table_it_is_when_another_data_set_is_chosen(compare, qtbot, small_sim):
    """Compared on one data set, then another opened (the picker follows it): the status says the table is of
    the first, and Compare compares on the second."""
    from widget_harness import add_table

    viewer, widget = compare
    widget.set_checked(["rcc"])
    press(widget.compare_button)
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=90_000)
    first = widget.dataset.value
    assert first in widget.status.value
    add_table(viewer, small_sim.locs.take(range(2000)), "second")
    assert widget.dataset.value == "second" and widget.rows  # the table is kept
    assert f"are of {first}" in widget.status.value and "on second" in widget.status.value
    widget.dataset.value = first
    assert widget.status.value == f"Compared 1 method(s) on {first}"


def test_hundreds_of_warnings_of_one_kind_are_one_entry_of_the_status(compare, qtbot):
    """DCC with 2-frame segments warns once per merged segment: the status gives that warning once, with how many
    more there were (it listed every one)."""
    viewer, widget = compare
    widget.set_checked(["dcc"])
    widget.panel("dcc").set_option("segment_frames", 2)
    press(widget.compare_button)
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=90_000)
    merged = [w for w in widget._warnings if "merged with its neighbour" in w]
    assert len(merged) > 50
    assert widget.status.value.count("merged with its neighbour") == 1
    assert f"(and {len(merged) - 1:,} more like it)" in widget.status.value
