"""Item 8: live preview only for runs that finish quickly, never on a method switch; a status line without empty
fields; public napari API only; layers built in the worker, not on the GUI thread."""

import re
import threading
import warnings
from pathlib import Path

import numpy as np
from widget_harness import drift_widget, open_file, press, run_estimate, wait_idle

import smlm_drift._napari.correction as correction_module
import smlm_drift._widgets.drift_widget as drift_widget_module

SRC = Path(drift_widget_module.__file__).resolve().parents[1]


def test_changing_an_option_of_a_quick_method_re_estimates_in_place(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    first = run_estimate(qtbot, widget, "rcc")
    layer = viewer.layers["sim_locs corrected"]
    widget.set_option("segment_frames", 150)  # spin box change: the preview re-runs after the debounce
    qtbot.waitUntil(lambda: widget.correction is not first and not widget.runner.alive, timeout=60_000)
    assert widget.correction.result.parameters["segment_frames"] == 150
    assert viewer.layers["sim_locs corrected"] is layer  # updated in place
    np.testing.assert_allclose(layer.data[:, 1], widget.correction.corrected.x_nm)


def test_switching_the_method_never_starts_a_run(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    first = run_estimate(qtbot, widget, "rcc")
    widget.method.value = "smss-bayes"
    widget.set_option("max_iter", 3)  # an option of the new method
    qtbot.wait(drift_widget_module.PREVIEW_DEBOUNCE_MS + 300)
    assert not widget.runner.alive and widget.correction is first
    assert "press Estimate" in widget.status.value


def test_preview_waits_for_estimate_after_a_long_run(make_napari_viewer, qtbot, sim_file, monkeypatch):
    monkeypatch.setattr(drift_widget_module, "PREVIEW_MAX_SECONDS", 0.0)  # every run counts as long
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    first = run_estimate(qtbot, widget, "rcc")
    widget.set_option("segment_frames", 150)
    qtbot.wait(drift_widget_module.PREVIEW_DEBOUNCE_MS + 300)
    assert not widget.runner.alive and widget.correction is first
    assert "Live preview waits for Estimate" in widget.status.value
    press(widget.estimate_button)
    wait_idle(qtbot, widget)
    assert widget.correction.result.parameters["segment_frames"] == 150


def test_the_status_shows_the_time_the_preview_rule_goes_by(make_napari_viewer, qtbot, sim_file, monkeypatch):
    """The rule counts the seconds from Estimate to the corrected view; where they are longer than the estimate's
    own (here a slow correction step), the status says so, and the hint quotes the same number (the status had
    said 2.77 s and the hint 'the last run took 3.3 s')."""
    real = drift_widget_module.correct_dataset

    def slow(*args, **kwargs):
        done = real(*args, **kwargs)
        threading.Event().wait(0.4)  # applying and rendering a large table
        return done

    monkeypatch.setattr(drift_widget_module, "correct_dataset", slow)
    monkeypatch.setattr(drift_widget_module, "PREVIEW_MAX_SECONDS", 0.3)
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    first = run_estimate(qtbot, widget, "rcc")
    waited = re.search(r"(\d+\.\d) s to the corrected view", widget.status.value)
    assert waited and float(waited.group(1)) >= first.result.seconds + 0.35, widget.status.value
    widget.set_option("segment_frames", 150)
    qtbot.wait(drift_widget_module.PREVIEW_DEBOUNCE_MS + 300)
    assert f"the last run took {waited.group(1)} s to the corrected view" in widget.status.value


def test_status_line_has_no_empty_fields(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    for method in ("auto", "rcc", "plss"):
        run_estimate(qtbot, widget, method)
        status = widget.status.value
        assert not re.search(r";\s*;|;\s*$|^\s*;|:\s*;", status), status
        assert re.search(r"\d+\.\d\d s", status)


def test_no_private_napari_api(make_napari_viewer, qtbot, sim_file):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viewer = make_napari_viewer()
        open_file(viewer, sim_file["locs"])
        widget = drift_widget(viewer, qtbot)
        run_estimate(qtbot, widget, "plss")
    assert not [w for w in caught if "Private attribute access" in str(w.message)]
    for path in list((SRC / "_widgets").glob("*.py")) + list((SRC / "_napari").glob("*.py")):
        text = path.read_text()
        assert "_type_string" not in text and not re.search(r"\b(layer|viewer|layers)\._[a-z]", text), path


def test_layer_data_is_built_in_the_worker(make_napari_viewer, qtbot, sim_file, monkeypatch):
    threads = []
    real = correction_module.table_layer_data

    def recording(*args, **kwargs):
        threads.append(threading.current_thread())
        return real(*args, **kwargs)

    monkeypatch.setattr(correction_module, "table_layer_data", recording)
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    assert threads and all(t is not threading.main_thread() for t in threads)


def test_napari_helpers_live_in_the_napari_tier():
    import smlm_drift._napari.datasets as datasets

    for name in ("find_datasets", "layer_table", "update_or_add", "remove_owned"):
        assert callable(getattr(datasets, name))
    for path in (SRC / "_widgets").glob("*.py"):
        assert not re.search(r"^def (localization_layers|layer_table|_?update_or_add)\b", path.read_text(), re.M)


def test_the_error_estimate_runs_on_estimate_but_never_in_the_live_preview(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    widget.estimate_error.value = True
    first = run_estimate(qtbot, widget, "rcc")
    assert first.result.quality.rmse_estimate_nm is not None
    assert "estimated error" in widget.status.value and "estimated error n/a" not in widget.status.value
    # the status gives the time of the whole run, halves and FRC included, beside the estimate's own
    total = first.result.quality.total_seconds
    assert total > first.result.seconds and f"({total:.1f} s with the error estimate)" in widget.status.value
    widget.set_option("segment_frames", 150)  # the live preview re-runs, without the split halves
    qtbot.waitUntil(lambda: widget.correction is not first and not widget.runner.alive, timeout=60_000)
    assert widget.correction.result.quality.rmse_estimate_nm is None
