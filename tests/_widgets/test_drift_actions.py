"""Item 6: saving: ``<stem>_undrift`` suggested next to the source in the source's format when it is writable
(Picasso HDF5 otherwise), the default suffix, the pixel size asked for a Picasso file of an nm-only table, never
over the source; Save drift trace…; Apply drift from file… to another data set."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from widget_harness import Dialogs, add_table, drift_widget, open_file, press, run_estimate, wait_idle

from smlm_drift import LocalizationTable, apply_drift, read_drift_csv, read_localizations, write_localizations
from smlm_drift._widgets.drift_actions import corrected_suffix


@pytest.fixture
def corrected(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    return viewer, widget


def test_a_thunderstorm_source_is_saved_as_undrift_csv_next_to_it_without_a_pixel_size(corrected, sim_file,
                                                                                      monkeypatch):
    _, widget = corrected
    dialogs = Dialogs(monkeypatch, save=lambda start: start)  # the user takes the suggestion
    press(widget.files.save_button)
    title, start, filters, initial = dialogs.asked["save"]
    assert Path(start) == Path(sim_file["locs"]).with_name("sim_locs_undrift.csv")
    assert initial.startswith("ThunderSTORM CSV")
    assert "pixel" not in dialogs.asked  # a CSV stores nm: nothing to ask
    back = read_localizations(start)
    assert back.source_format == "thunderstorm" and len(back) == len(widget.correction.corrected)
    np.testing.assert_allclose(back.x_nm, widget.correction.corrected.x_nm)


@pytest.mark.parametrize(("source_format", "pixel_nm", "suffix"), [
    ("thunderstorm", None, "_undrift.csv"), ("picasso", 130.0, "_undrift.hdf5"),  # the source's own, writable
    ("smap", 100.0, "_undrift.hdf5"), ("napari-points", 100.0, "_undrift.hdf5"),  # no writer: Picasso's pixels
    ("smap", None, "_undrift.csv"), ("memory", None, "_undrift.csv"),  # no pixel size (a simulation): nm, CSV
])
def test_the_suggested_format_is_the_sources_when_it_is_writable(source_format, pixel_nm, suffix):
    locs = LocalizationTable.from_arrays(frame=np.arange(3), x_nm=np.zeros(3), y_nm=np.zeros(3),
                                         pixel_size_nm=pixel_nm)
    assert corrected_suffix(replace(locs, source_format=source_format)) == suffix


def test_a_picasso_source_is_saved_as_undrift_hdf5_with_its_pixel_size(make_napari_viewer, qtbot, small_sim,
                                                                       tmp_path, monkeypatch):
    source = tmp_path / "cell_locs.hdf5"
    write_localizations(small_sim.locs, source, pixel_size_nm=110.0)
    viewer = make_napari_viewer()
    open_file(viewer, source)
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    dialogs = Dialogs(monkeypatch, save=lambda start: start)
    press(widget.files.save_button)
    title, start, filters, initial = dialogs.asked["save"]
    assert Path(start) == tmp_path / "cell_locs_undrift.hdf5" and initial.startswith("Picasso HDF5")
    assert "pixel" not in dialogs.asked  # the source's pixel size is kept
    assert read_localizations(start).pixel_size_nm == pytest.approx(110.0)


def test_saving_as_picasso_asks_the_pixel_size_of_an_nm_table(corrected, tmp_path, monkeypatch):
    _, widget = corrected
    assert widget.correction.corrected.pixel_size_nm is None  # a ThunderSTORM file in nm: no camera pixel
    target = tmp_path / "sim_locs_undrift.hdf5"
    dialogs = Dialogs(monkeypatch, save=str(target), pixel=107.0)
    press(widget.files.save_button)
    assert "sim_locs_undrift.hdf5" in dialogs.asked["pixel"][1]  # the question names the file it is for
    back = read_localizations(target)
    assert back.pixel_size_nm == pytest.approx(107.0)
    np.testing.assert_allclose(back.x_nm, widget.correction.corrected.x_nm, atol=1e-3)  # float32 pixels
    assert back.metadata["picasso_info"][-1]["Drift correction"]["method"] == "rcc"


def test_cancelling_the_pixel_size_writes_nothing(corrected, tmp_path, monkeypatch):
    _, widget = corrected
    target = tmp_path / "out_undrift.hdf5"
    Dialogs(monkeypatch, save=str(target), pixel=None)
    press(widget.files.save_button)
    assert not target.exists() and not target.with_suffix(".yaml").exists()


def test_a_name_without_extension_gets_the_filter_suffix(corrected, tmp_path, monkeypatch):
    _, widget = corrected
    Dialogs(monkeypatch, save=str(tmp_path / "typed_name"), pixel=100.0)  # the preselected filter: CSV
    press(widget.files.save_button)
    assert (tmp_path / "typed_name.csv").is_file() and not (tmp_path / "typed_name.hdf5").exists()


def test_saving_over_the_source_is_refused_in_the_widgets_words(corrected, sim_file, monkeypatch, notifications):
    _, widget = corrected
    source = Path(sim_file["locs"])
    original = source.read_bytes()
    Dialogs(monkeypatch, save=str(source))  # the user picks the file the localizations came from
    press(widget.files.save_button)
    refusal = "Can't overwrite sim_locs.csv: the localizations were read from it; choose another name."
    assert widget.status.value == refusal and widget.status_level == "error"
    assert any(m == refusal for s, m in notifications if "error" in s.lower())
    assert source.read_bytes() == original


def test_csv_keeps_every_column_and_row(corrected, sim_file, tmp_path, monkeypatch):
    _, widget = corrected
    target = tmp_path / "corrected.csv"
    Dialogs(monkeypatch, save=str(target))
    press(widget.files.save_button)
    back, original = read_localizations(target), read_localizations(sim_file["locs"])
    assert list(back.columns) == list(original.columns) and len(back) == len(original)
    np.testing.assert_allclose(back.x_nm, widget.correction.corrected.x_nm)
    with pytest.raises(ValueError, match="pass pixel_size_nm"):
        widget.files.save_corrected(tmp_path / "no_pixel.hdf5")  # from Python: the writer's clear error


def test_save_drift_trace_round_trip(corrected, sim_file, tmp_path, monkeypatch):
    _, widget = corrected
    dialogs = Dialogs(monkeypatch, save=str(tmp_path / "trace.csv"))
    press(widget.files.save_trace_button)
    assert Path(dialogs.asked["save"][1]).name == "sim_locs_drift.csv"
    back = read_drift_csv(tmp_path / "trace.csv", frame_origin=widget.correction.locs.frame_origin)
    np.testing.assert_array_equal(back.frames, widget.correction.result.frames)
    np.testing.assert_allclose(back.drift_nm, widget.correction.result.drift_nm)


def test_apply_drift_from_file_corrects_another_channel(make_napari_viewer, qtbot, small_sim, tmp_path, monkeypatch):
    """Estimate on one channel, save the trace, apply it to a second channel opened later."""
    viewer = make_napari_viewer()
    channel_a = small_sim.locs.take(np.arange(0, len(small_sim.locs), 2))
    channel_b = small_sim.locs.take(np.arange(1, len(small_sim.locs), 2))
    add_table(viewer, channel_a, "channel A")
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    trace = tmp_path / "a_drift.csv"
    widget.files.save_trace(trace)
    add_table(viewer, channel_b, "channel B")
    assert widget.dataset.value == "channel B"
    Dialogs(monkeypatch, open_=str(trace))
    press(widget.files.apply_button)
    wait_idle(qtbot, widget)
    assert widget.correction.name == "channel B" and widget.correction.method == "file"
    expected = apply_drift(channel_b, read_drift_csv(trace))
    layer = viewer.layers["channel B corrected"]
    np.testing.assert_allclose(layer.data[:, 1], expected.x_nm)
    np.testing.assert_allclose(layer.data[:, 0], expected.y_nm)
    assert widget.trace.series[0].label == "from file"


def test_apply_drift_that_misses_frames_warns(make_napari_viewer, qtbot, small_sim, tmp_path, monkeypatch,
                                             notifications):
    viewer = make_napari_viewer()
    add_table(viewer, small_sim.locs, "cell")
    widget = drift_widget(viewer, qtbot)
    short = tmp_path / "short_drift.csv"
    short.write_text("frame,x_nm,y_nm\n0,0,0\n100,5,5\n")
    Dialogs(monkeypatch, open_=str(short))
    press(widget.files.apply_button)
    wait_idle(qtbot, widget)
    assert widget.status_level == "warning" and "covers frames 0..100" in widget.status.value
    assert any("covers frames 0..100" in m for s, m in notifications if "warning" in s.lower())


def test_a_broken_drift_file_is_a_clear_error(make_napari_viewer, qtbot, small_sim, tmp_path, monkeypatch):
    viewer = make_napari_viewer()
    add_table(viewer, small_sim.locs, "cell")
    widget = drift_widget(viewer, qtbot)
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    Dialogs(monkeypatch, open_=str(bad))
    names = [layer.name for layer in viewer.layers]
    press(widget.files.apply_button)
    assert widget.status_level == "error" and "needs columns" in widget.status.value
    assert [layer.name for layer in viewer.layers] == names


def test_the_bundled_sample_is_not_written_into_the_package(make_napari_viewer, qtbot, monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    viewer = make_napari_viewer()
    viewer.open_sample("napari-smlm-drift", "beads")
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "plss")
    dialogs = Dialogs(monkeypatch)  # the user cancels the dialog
    press(widget.files.save_button)
    assert Path(dialogs.asked["save"][1]) == tmp_path / "bead_locs_3_undrift.csv"  # a ThunderSTORM CSV


def test_apply_drift_from_file_computes_the_frc_like_an_estimate(make_napari_viewer, qtbot, small_sim, tmp_path,
                                                                 monkeypatch):
    """The FRC line after a drift applied from a file is a resolution, not "…" (being computed) for ever; the
    status names the file applied."""
    viewer = make_napari_viewer()
    add_table(viewer, small_sim.locs, "cell")
    widget = drift_widget(viewer, qtbot)
    trace = tmp_path / "cell_drift.csv"
    small_sim.truth.drift.to_csv(trace)
    Dialogs(monkeypatch, open_=str(trace))
    press(widget.files.apply_button)
    wait_idle(qtbot, widget)
    assert widget.correction.method == "file"
    assert widget.status.value.startswith("drift from cell_drift.csv applied")  # which file: not just "file"
    assert widget.frc["before"] is not None and widget.frc["after"] is not None
    assert "…" not in widget.frc_label.value and " nm" in widget.frc_label.value
