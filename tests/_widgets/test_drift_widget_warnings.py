"""Item 2: nothing goes wrong silently.  Every warning of a run is a napari warning notification and an amber
status line; a trace that was not measured says so and is not offered for saving."""

import numpy as np
import pytest
from widget_harness import add_table, drift_widget, open_file, press, run_estimate, wait_idle



def _warnings(notifications):
    return [message for severity, message in notifications if "warning" in severity.lower()]


@pytest.mark.parametrize("method", ["auto", "rcc", "plss", "smss-bayes"])
def test_100_localizations_over_10000_frames_are_refused_visibly(make_napari_viewer, qtbot, sparse_table, method):
    """No structure is seen twice in them: any drift would be noise, so no drift is estimated (issue 18)."""
    viewer = make_napari_viewer()
    add_table(viewer, sparse_table, "sparse")
    widget = drift_widget(viewer, qtbot)
    widget.method.value = method
    press(widget.estimate_button)
    wait_idle(qtbot, widget)
    assert widget.correction is None
    assert widget.status_level == "error"
    assert "100 localizations over" in widget.status.value and "no structure is seen twice" in widget.status.value


def test_rcc_segments_too_sparse_to_correlate_are_named(make_napari_viewer, qtbot, notifications):
    from smlm_drift.simulate import simulate

    sim = simulate(n_frames=3000, locs_per_frame=1.0, field_nm=3000, n_filaments=3, drift="smooth",
                   drift_max_nm=50, rng=1)
    viewer = make_napari_viewer()
    add_table(viewer, sim.locs, "sparse")
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc", segment_frames=50)  # ~50 localizations per segment
    assert any("localizations per segment" in m for m in _warnings(notifications))


def test_engine_warnings_reach_the_notifications_and_the_status(make_napari_viewer, qtbot, shared_data,
                                                                notifications):
    """rcc on the ThunderSTORM 3D example finds no usable correlation and returns zero x/y drift (it warns)."""
    viewer = make_napari_viewer()
    open_file(viewer, shared_data / "thunderstorm-3d-leterrier" / "ThunderSTORM_TS3D.csv")
    widget = drift_widget(viewer, qtbot)
    correction = run_estimate(qtbot, widget, "rcc")
    engine = "no pair of segments has a usable correlation"
    assert any(engine in m for m in _warnings(notifications))  # the estimator's own warning, as a notification
    # in the widget's words there: the controls it names by their labels, as the status does
    assert any("('Segment length', segment_frames)" in m for m in _warnings(notifications) if engine in m)
    assert any(engine in m for m in widget.run_warnings) and engine in widget.status.value
    assert widget.status_level == "warning"
    # the flat trace says it was not measured and cannot be saved as a result
    assert not np.any(correction.result.axis("x")) and not np.any(correction.result.axis("y"))
    series = widget.trace.series[0]
    assert set(series.unmeasured) == {"x", "y"}
    assert "not measured" in " ".join(t.get_text() for t in widget.trace.plot.figure.axes[0].texts)
    assert not widget.files.save_button.enabled and not widget.files.save_trace_button.enabled
    # choosing another method to follow the warning's advice keeps the warning in view
    widget.method.value = "smss-bayes"
    assert "press Estimate" in widget.status.value and engine in widget.status.value
    assert widget.status_level == "warning"
    assert "not measured" in widget.files.save_button.tooltip


def test_a_clean_run_has_a_plain_status(make_napari_viewer, qtbot, sim_file, notifications):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "smss-bayes")
    assert _warnings(notifications) == [] and widget.run_warnings == []
    assert widget.status_level == "info" and widget.status.native.styleSheet() == ""
    assert widget.files.save_button.enabled


def test_a_failed_run_is_an_error_status_and_leaves_the_viewer_alone(make_napari_viewer, qtbot, sim_file,
                                                                      notifications, monkeypatch):
    import smlm_drift._widgets.drift_widget as module

    def broken(*args, **kwargs):
        raise ValueError("segment_frames must be <= the number of frames, got 10^9")

    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    names = [layer.name for layer in viewer.layers]
    monkeypatch.setattr(module, "correct_dataset", broken)
    widget.estimate_button.native.click()
    qtbot.waitUntil(lambda: not widget.runner.alive, timeout=30_000)
    # in the widget's words: the control's label with the option's name
    assert widget.status_level == "error" and "'Segment length' (segment_frames) must be" in widget.status.value
    assert any("'Segment length' (segment_frames) must be" in m for s, m in notifications if "error" in s.lower())
    assert [layer.name for layer in viewer.layers] == names and widget.estimate_button.enabled


def test_a_worse_frc_after_the_correction_is_a_warning_and_saving_says_so(make_napari_viewer, qtbot, sim_file):
    """The UX review's case: "FRC resolution: before 868.0 nm, after 1258.5 nm" was reported without comment."""
    from smlm_drift._napari.correction import FrcResolution
    from smlm_drift._widgets.drift_actions import SAVE_TIP
    from smlm_drift._widgets.drift_widget import STATUS_COLOURS

    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")  # a finished correction and its FRC, then the values of the review
    widget.show_frc(FrcResolution(868.0, 10.0), FrcResolution(1258.5, 10.0))
    text = widget.frc_label.value
    assert text.startswith("FRC resolution: before 868.0 nm, after 1258.5 nm\n")
    assert "the correction made the FRC resolution worse" in text and "probably not reliable" in text
    assert STATUS_COLOURS["warning"] in widget.frc_label.native.styleSheet()
    assert widget.files.save_button.tooltip.startswith("Warning: the correction made the FRC resolution worse")
    widget.show_frc(FrcResolution(868.0, 10.0), FrcResolution(52.0, 10.0))
    assert widget.frc_label.value == "FRC resolution: before 868.0 nm, after 52.0 nm"
    assert widget.frc_label.native.styleSheet() == "" and widget.files.save_button.tooltip == SAVE_TIP


def test_the_frc_of_a_good_correction_is_no_warning(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "smss-bayes")
    before, after = widget.frc["before"], widget.frc["after"]
    assert after.nm < before.nm and "worse" not in widget.frc_label.value
    assert widget.frc_label.native.styleSheet() == ""


def test_a_warning_the_status_shows_is_not_notified_again_by_the_next_run(make_napari_viewer, qtbot, notifications,
                                                                          monkeypatch):
    """The live preview re-runs after each option change: the same warnings would stack up as notifications.
    Those the status shows for this data set and method are not notified again (they stay in the status); a
    new one is, and so are those of another method."""
    import warnings

    import smlm_drift._widgets.drift_widget as module
    from smlm_drift._napari.methods import in_widget_terms
    from smlm_drift.simulate import simulate

    real = module.correct_dataset

    def warning(*args, **kwargs):  # an estimator's warning, reported from the worker as the engine's are
        warnings.warn("the estimator is not sure", UserWarning, stacklevel=2)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, "correct_dataset", warning)
    monkeypatch.setattr(module, "PREVIEW_MAX_SECONDS", 1e9)  # the preview re-runs whatever the machine
    sim = simulate(n_frames=3000, locs_per_frame=1.0, field_nm=3000, n_filaments=3, drift="smooth",
                   drift_max_nm=50, rng=1)
    viewer = make_napari_viewer()
    add_table(viewer, sim.locs, "sparse")
    widget = drift_widget(viewer, qtbot)
    first = run_estimate(qtbot, widget, "rcc", segment_frames=50)  # the widget's check: too few per segment
    warned = _warnings(notifications)
    assert any("localizations per segment" in m for m in warned) and "the estimator is not sure" in warned

    def in_status():
        """The warnings of the last run, in the dock's words (the status shows them all)."""
        shown = {in_widget_terms(m) for m in (*widget.run_warnings, *widget.correction.warnings)}
        assert widget.status_level == "warning" and all(m in widget.status.value for m in shown)
        return shown

    assert len(warned) == len(set(warned)) and set(warned) == in_status()

    def again(run):
        """The notifications of the run `run` starts, and its warnings."""
        before = len(notifications)
        run()
        return set(_warnings(notifications[before:])), in_status()

    def preview():
        widget.set_option("interpolation", "linear")  # the live preview re-runs
        qtbot.waitUntil(lambda: widget.correction is not first and not widget.runner.alive, timeout=60_000)

    notified, shown = again(preview)
    assert widget.correction.result.parameters["interpolation"] == "linear"
    assert "the estimator is not sure" in shown and any("localizations per segment" in m for m in shown)
    assert notified == shown - set(warned)  # those the status showed are not notified again; new ones are
    previous = shown
    notified, shown = again(lambda: run_estimate(qtbot, widget))  # Estimate pressed again: the same
    assert notified == shown - previous and "the estimator is not sure" not in notified
    notified, shown = again(lambda: run_estimate(qtbot, widget, segment_frames=40))
    assert [m for m in notified if "localizations per segment" in m]  # its count changed: a new warning
    notified, shown = again(lambda: run_estimate(qtbot, widget, "dcc"))  # another method: all notified
    assert notified == shown and "the estimator is not sure" in notified


def test_hundreds_of_warnings_of_one_kind_are_one_notification_and_one_status_entry(make_napari_viewer, qtbot,
                                                                                     small_sim, notifications):
    """DCC with 2-frame segments merges hundreds of segments, each with a warning of its own frames: one
    notification of that kind (there was one per segment, hundreds stacked on the canvas) and one entry in
    the status saying how many more there were."""
    viewer = make_napari_viewer()
    add_table(viewer, small_sim.locs, "cell")
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "dcc", segment_frames=2)
    merged = [w for w in widget.run_warnings if "merged with its neighbour" in w]
    assert len(merged) > 50  # the estimator's own warnings, one per segment
    notified = [m for m in _warnings(notifications) if "merged with its neighbour" in m]
    assert len(notified) == 1
    status = widget.status.value
    assert status.count("merged with its neighbour") == 1
    assert f"(and {len(merged) - 1:,} more like it)" in status
