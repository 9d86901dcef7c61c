"""Item 6: saving: ``<stem>_undrift.hdf5`` suggested next to the source, the default suffix, the pixel size asked
for a Picasso file of an nm-only table; Save drift trace…; Apply drift from file… to another data set."""

from pathlib import Path

import numpy as np
import pytest
from qtpy.QtWidgets import QFileDialog, QInputDialog
from widget_harness import add_table, drift_widget, open_file, press, run_estimate, wait_idle

from smlm_drift import apply_drift, read_drift_csv, read_localizations


class Dialogs:
    """Stands in for the modal dialogs: records what they were asked, answers as the test says."""

    def __init__(self, monkeypatch, *, save=None, open_=None, pixel=None):
        self.asked: dict[str, tuple] = {}

        def get_save(parent, title, start, filters, initial=""):
            self.asked["save"] = (title, start, filters, initial)
            return (save(start) if callable(save) else save or "", initial)

        def get_open(parent, title, folder, filters):
            self.asked["open"] = (title, folder, filters)
            return (open_ or "", "")

        def get_double(parent, title, text, value, low, high, decimals):
            self.asked["pixel"] = (title, text, value)
            return (pixel, True) if pixel is not None else (value, False)

        monkeypatch.setattr(QFileDialog, "getSaveFileName", staticmethod(get_save))
        monkeypatch.setattr(QFileDialog, "getOpenFileName", staticmethod(get_open))
        monkeypatch.setattr(QInputDialog, "getDouble", staticmethod(get_double))


@pytest.fixture
def corrected(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    return viewer, widget


def test_save_suggests_undrift_hdf5_next_to_the_source_and_asks_the_pixel_size(corrected, sim_file, monkeypatch):
    viewer, widget = corrected
    assert widget.correction.corrected.pixel_size_nm is None  # a ThunderSTORM file in nm: no camera pixel
    dialogs = Dialogs(monkeypatch, save=lambda start: start, pixel=107.0)
    press(widget.files.save_button)
    title, start, filters, initial = dialogs.asked["save"]
    assert Path(start) == Path(sim_file["locs"]).with_name("sim_locs_undrift.hdf5")
    assert initial.startswith("Picasso HDF5")
    assert "sim_locs_undrift.hdf5" in dialogs.asked["pixel"][1]  # the question names the file it is for
    back = read_localizations(start)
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
    Dialogs(monkeypatch, save=str(tmp_path / "typed_name"), pixel=100.0)
    press(widget.files.save_button)
    assert (tmp_path / "typed_name.hdf5").is_file()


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
    assert Path(dialogs.asked["save"][1]) == tmp_path / "bead_locs_3_undrift.hdf5"
