"""Open file… in the Drift correction dock: a file opens as with File > Open (render, Points, a simulation's
truth); a ThunderSTORM CSV with blank or NaN positions, which File > Open refuses, opens without those rows
once the user says Yes, and not at all on No.  The file itself is never changed."""

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from widget_harness import Dialogs, drift_widget, press

from smlm_drift import read_localizations
from smlm_drift._napari.results import TRUTH_KEY

#: Data rows (0-based) whose x or y cell the test blanks or sets to NaN; the file's line is the row + 2.
HOLES = {10: "x blank", 57: "y nan", 300: "x nan"}


def _with_holes(sim_file, tmp_path):
    """``holes_locs.csv``: the simulation with the cells of HOLES emptied, and its truth beside it."""
    lines = Path(sim_file["locs"]).read_text().splitlines(keepends=True)
    for row, what in HOLES.items():
        cells = lines[row + 1].split(",")
        cells[1 if what.startswith("x") else 2] = "" if what.endswith("blank") else "nan"
        lines[row + 1] = ",".join(cells)
    path = tmp_path / "holes_locs.csv"
    path.write_text("".join(lines))
    shutil.copy(sim_file["drift"], tmp_path / "holes_drift.csv")  # the companion truth, as simulate writes it
    return path


@pytest.fixture
def holes(sim_file, tmp_path):
    return _with_holes(sim_file, tmp_path)


def test_yes_opens_the_other_rows_with_their_truth_and_leaves_the_file_alone(make_napari_viewer, qtbot, holes,
                                                                             sim_file, monkeypatch, notifications):
    viewer = make_napari_viewer()
    widget = drift_widget(viewer, qtbot)
    original = holes.read_bytes()
    total = len(read_localizations(sim_file["locs"]))
    dialogs = Dialogs(monkeypatch, open_=str(holes), yes=True)
    with warnings.catch_warnings(record=True) as caught:  # a warning would be a second message (a notification)
        warnings.simplefilter("always")
        press(widget.files.open_button)
    # the user is told once, in the status (below): not again by the reader's "dropped 3 of ..." warning
    assert not [w for w in caught if "dropped" in str(w.message)]
    assert not [m for _, m in notifications if "dropped" in m]
    title, question, default = dialogs.asked["question"]
    first_line = min(HOLES) + 2
    assert question == (f"3 of {total:,} rows of holes_locs.csv have no valid x/y or frame (first at file line "
                        f"{first_line}). Open the other {total - 3:,}? The corrected table you save will not "
                        "contain the 3 rows.")
    assert holes.read_text().splitlines()[first_line - 1].split(",")[1] == ""  # that line is the blank x
    assert [layer.name for layer in viewer.layers] == ["holes_locs render", "holes_locs"]
    dataset = widget.dataset.current()
    assert widget.dataset.value == "holes_locs" and len(dataset.table()) == total - 3
    assert len(viewer.layers["holes_locs"].data) == total - 3
    kept = np.ones(total, bool)
    kept[list(HOLES)] = False
    np.testing.assert_allclose(dataset.table().x_nm, read_localizations(sim_file["locs"]).x_nm[kept])
    assert dataset.metadata.get(TRUTH_KEY) is not None  # holes_drift.csv, as File > Open finds it
    assert widget.status.value == (f"Opened holes_locs.csv without its 3 rows that have no valid x/y or frame: "
                                   f"{total - 3:,} localizations. Choose a method and press Estimate.")
    assert holes.read_bytes() == original


def test_other_warnings_of_the_read_still_reach_the_user(make_napari_viewer, qtbot, holes, monkeypatch):
    """Only the warning of the rows the user agreed to drop is held back."""
    import smlm_drift._widgets.drift_actions as actions

    real = actions.read_layers

    def reading(path, **kwargs):
        if kwargs.get("drop_invalid"):
            warnings.warn("something else about this file", UserWarning, stacklevel=2)
        return real(path, **kwargs)

    monkeypatch.setattr(actions, "read_layers", reading)
    widget = drift_widget(make_napari_viewer(), qtbot)
    Dialogs(monkeypatch, open_=str(holes), yes=True)
    with pytest.warns(UserWarning, match="something else about this file") as caught:
        press(widget.files.open_button)
    assert not [w for w in caught if "dropped" in str(w.message)]


def test_no_opens_nothing_and_leaves_the_viewer_unchanged(make_napari_viewer, qtbot, holes, sim_file, monkeypatch):
    viewer = make_napari_viewer()
    viewer.open(sim_file["locs"], plugin="napari-smlm-drift")
    widget = drift_widget(viewer, qtbot)
    before = [(layer.name, len(layer.data)) for layer in viewer.layers]
    chosen = widget.dataset.value
    original = holes.read_bytes()
    dialogs = Dialogs(monkeypatch, open_=str(holes), yes=False)
    assert widget.files.open_file_dialog() is None
    assert "question" in dialogs.asked
    assert [(layer.name, len(layer.data)) for layer in viewer.layers] == before
    assert widget.dataset.value == chosen
    assert widget.status.value == "holes_locs.csv was not opened."
    assert holes.read_bytes() == original


def test_a_clean_file_opens_without_a_question(make_napari_viewer, qtbot, sim_file, monkeypatch):
    viewer = make_napari_viewer()
    widget = drift_widget(viewer, qtbot)
    dialogs = Dialogs(monkeypatch, open_=sim_file["locs"])  # a question would fail the test
    added = widget.files.open_file_dialog()
    assert [layer.name for layer in added] == ["sim_locs render", "sim_locs"]
    assert dialogs.asked["open"][2].startswith("Localization files (*.csv")
    assert widget.dataset.current().metadata.get(TRUTH_KEY) is not None
    assert len(widget.dataset.current().table()) == len(read_localizations(sim_file["locs"]))


def test_a_broken_file_is_a_clear_error_and_opens_nothing(make_napari_viewer, qtbot, tmp_path, monkeypatch,
                                                          notifications):
    viewer = make_napari_viewer()
    widget = drift_widget(viewer, qtbot)
    broken = tmp_path / "broken.csv"
    broken.write_text('"frame","x [nm]","intensity [photon]"\n1,2,3\n')
    Dialogs(monkeypatch, open_=str(broken))
    assert widget.files.open_file_dialog() is None
    assert len(viewer.layers) == 0
    assert widget.status_level == "error" and "no y position column" in widget.status.value
    assert any("no y position column" in m for s, m in notifications if "error" in s.lower())


def test_the_open_filter_names_the_readers_file_patterns():
    from importlib import resources

    import yaml

    from smlm_drift._widgets.file_dialogs import OPEN_FILTERS

    manifest = yaml.safe_load(resources.files("smlm_drift").joinpath("napari.yaml").read_text())
    patterns = manifest["contributions"]["readers"][0]["filename_patterns"]
    (only,) = OPEN_FILTERS
    assert only == f"Localization files ({' '.join(patterns)})"


def test_a_picasso_file_without_its_yaml_opens_with_the_pixel_size_asked_for(make_napari_viewer, qtbot,
                                                                             picasso_without_yaml, monkeypatch):
    """Its YAML (the camera pixel size) lost: Open file… asks for the pixel size and opens it (it failed with
    advice for the Python API and the command line)."""
    path, table = picasso_without_yaml
    viewer = make_napari_viewer()
    widget = drift_widget(viewer, qtbot)
    dialogs = Dialogs(monkeypatch, open_=str(path), pixel=130.0)
    press(widget.files.open_button)
    assert "cell.hdf5" in dialogs.asked["pixel"][1]
    assert widget.dataset.value == "cell"
    locs = widget.dataset.current().table()
    assert locs.pixel_size_nm == 130.0
    np.testing.assert_allclose(locs.x_nm, table.x_nm, atol=1e-3)
    assert not path.with_suffix(".yaml").exists()  # the file is left as it is


def test_cancelling_the_pixel_size_opens_nothing(make_napari_viewer, qtbot, picasso_without_yaml, monkeypatch):
    path, _ = picasso_without_yaml
    viewer = make_napari_viewer()
    widget = drift_widget(viewer, qtbot)
    Dialogs(monkeypatch, open_=str(path), pixel=None)
    press(widget.files.open_button)
    assert len(viewer.layers) == 0 and widget.status.value == "cell.hdf5 was not opened."


@pytest.mark.parametrize("answer", [True, False])
def test_a_table_without_frames_opens_with_its_rows_as_frames_once_the_user_says_yes(make_napari_viewer, qtbot,
                                                                                    tmp_path, monkeypatch, answer):
    """A ThunderSTORM table of positions only (a bead trace export): File > Open says how to open it, in the
    viewer's words; Open file… asks whether to number its rows as frames (the advice had been to pass
    missing_frames='row', which napari offers no way to do)."""
    from smlm_drift._napari.reader import read_layers

    rng = np.random.default_rng(3)
    path = tmp_path / "trace.csv"
    xy = 1000 + np.cumsum(rng.normal(0, 2, (200, 2)), axis=0)
    path.write_text("x [nm],y [nm]\n" + "".join(f"{x:.3f},{y:.3f}\n" for x, y in xy))
    original = path.read_bytes()
    with pytest.raises(ValueError, match=r"trace\.csv has no frame column: open it with 'Open file…' in the Drift "
                                         r"correction dock.*smlm-drift convert trace\.csv trace_frames\.csv "
                                         r"--missing-frames row"):
        read_layers(str(path))
    viewer = make_napari_viewer()
    widget = drift_widget(viewer, qtbot)
    dialogs = Dialogs(monkeypatch, open_=str(path), yes=answer)
    added = widget.files.open_file_dialog()
    title, question, _ = dialogs.asked["question"]
    assert title == "No frame column" and question.startswith("trace.csv has no frame column.")
    if answer:
        table = widget.dataset.current().table()
        np.testing.assert_array_equal(table.frame, np.arange(200))
        np.testing.assert_allclose(table.x_nm, xy[:, 0], atol=1e-3)
        assert added and widget.status.value.startswith("Opened trace.csv with its rows numbered as frames 1..200.")
    else:
        assert added is None and len(viewer.layers) == 0 and widget.status.value == "trace.csv was not opened."
    assert path.read_bytes() == original
