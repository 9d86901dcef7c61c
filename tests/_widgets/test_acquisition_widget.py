"""The Acquisition widget: several layers of one acquisition corrected into one frame of reference."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable, read_localizations
from smlm_drift._napari.layers import points_layer_data
from smlm_drift._widgets.acquisition_widget import AcquisitionWidget
from smlm_drift.acquisitions import estimate_acquisition_drift
from smlm_drift.simulate import simulate_preset

PART_FRAMES = 800
#: Stage move between the two movies (nm).
STAGE_OFFSET_NM = np.array([-230.0, 180.0])
#: The corrected layers sit on the same true sites within this (nm): RCC estimates good to ~2 nm.
TOL_COMMON_FRAME_NM = 3.0
WAIT_MS = 60_000


@pytest.fixture(scope="module")
def two_movies():
    sim = simulate_preset("dna-paint", n_frames=2 * PART_FRAMES, rng=5)
    locs, tables, sites = sim.locs, [], []
    for i in range(2):
        rows = (locs.frame >= i * PART_FRAMES) & (locs.frame < (i + 1) * PART_FRAMES)
        tables.append(LocalizationTable.from_arrays(
            frame=locs.frame[rows] - i * PART_FRAMES, x_nm=locs.x_nm[rows] + i * STAGE_OFFSET_NM[0],
            y_nm=locs.y_nm[rows] + i * STAGE_OFFSET_NM[1], uncertainty_nm=locs.uncertainty_nm[rows],
            n_frames=PART_FRAMES))
        sites.append(sim.truth.sites_nm[sim.truth.site[rows]])
    return tables, sites


def _viewer_with(make_napari_viewer, qtbot, tables):
    viewer = make_napari_viewer()
    for i, table in enumerate(tables):
        data, kwargs, _ = points_layer_data(table, name=f"movie{i}")
        viewer.add_points(data, **kwargs)
    widget = AcquisitionWidget(viewer)
    qtbot.addWidget(widget)
    return viewer, widget


def _offset_between_nm(corrected, sites):
    means = [np.mean(t.positions_nm(("x", "y")) - s, axis=0) for t, s in zip(corrected, sites)]
    return float(np.abs(means[1] - means[0]).max())


def test_run_in_worker_lands_layers_in_one_frame(make_napari_viewer, qtbot, two_movies, tmp_path):
    tables, sites = two_movies
    viewer, widget = _viewer_with(make_napari_viewer, qtbot, tables)
    widget.set_checked(["movie0", "movie1"])
    widget.mode_combo.setCurrentText("registered")
    widget.method_combo.setCurrentText("rcc")
    widget.run()
    qtbot.waitUntil(lambda: widget.run_button.isEnabled() and not widget.runner.busy, timeout=WAIT_MS)
    assert widget.result is not None, widget.status.text()
    assert _offset_between_nm(widget.corrected, sites) < TOL_COMMON_FRAME_NM
    np.testing.assert_allclose(viewer.layers["movie1 corrected"].data[:, 1], widget.corrected[1].x_nm)
    assert "registered: offsets" in widget.status.text()
    written = widget.save_corrected(tmp_path)
    assert [p.rsplit("/", 1)[1] for p in written] == ["movie0_undrift.csv", "movie1_undrift.csv"]
    np.testing.assert_allclose(read_localizations(written[1]).x_nm, widget.corrected[1].x_nm, atol=1e-3)


def test_result_handler_updates_layers_in_place(make_napari_viewer, qtbot, two_movies):
    tables, _ = two_movies
    viewer, widget = _viewer_with(make_napari_viewer, qtbot, tables)
    result = estimate_acquisition_drift(tables, mode="continuous", method="rcc")
    widget.show_result(["movie0", "movie1"], tables, result)
    n_layers = len(viewer.layers)
    assert {"movie0 corrected", "movie1 corrected"} <= {layer.name for layer in viewer.layers}
    shifted = result.drifts[1].replace(drift_nm=result.drifts[1].drift_nm + 100.0)
    moved = type(result)(mode=result.mode, drifts=(result.drifts[0], shifted), offsets_nm=result.offsets_nm,
                         frame_starts=result.frame_starts)
    widget.show_result(["movie0", "movie1"], tables, moved)
    assert len(viewer.layers) == n_layers  # updated, not added again
    np.testing.assert_allclose(viewer.layers["movie1 corrected"].data[:, 1], widget.corrected[1].x_nm)
    assert widget.save_button.isEnabled()
    # the corrected layers are shown instead of the files' own (every structure appeared twice)
    shown = {layer.name for layer in viewer.layers if layer.visible}
    assert {name for name in shown if not name.endswith(("corrected", "corrected render"))} == set(), shown
    assert {"movie0 corrected", "movie1 corrected"} <= shown
    # a continuous acquisition's numbers are the drift carried to each part, not offsets between files
    assert widget.status.text().startswith("continuous: drift at each part's first frame movie0: (+0.0, +0.0) nm")


def test_fewer_than_two_layers_is_an_error(make_napari_viewer, qtbot, two_movies):
    tables, _ = two_movies
    _, widget = _viewer_with(make_napari_viewer, qtbot, tables)
    widget.set_checked(["movie0"])
    widget.run()
    assert "check at least two layers" in widget.status.text() and widget.result is None


def test_files_opened_as_a_render_only_are_listed_and_corrected(make_napari_viewer, qtbot, two_movies,
                                                                monkeypatch):
    """Files of more localizations than the Points limit open as a render only (the reader's layers): they are
    parts of an acquisition too (the list was empty, and Run said to check two layers)."""
    from smlm_drift._napari import layers as layers_module
    from smlm_drift._napari.layers import table_layer_data

    tables, sites = two_movies
    monkeypatch.setattr(layers_module, "POINTS_LIMIT", 1000)  # these parts then open as the big files do
    viewer = make_napari_viewer()
    for i, table in enumerate(tables):
        for data, kwargs, kind in table_layer_data(table, name=f"movie{i}"):
            getattr(viewer, f"add_{kind}")(data, **kwargs)
    assert [layer.name for layer in viewer.layers] == ["movie0 render", "movie1 render"]
    widget = AcquisitionWidget(viewer)
    qtbot.addWidget(widget)
    assert [widget.layer_list.item(i).text() for i in range(widget.layer_list.count())] == ["movie0", "movie1"]
    widget.set_checked(["movie0", "movie1"])
    widget.mode_combo.setCurrentText("registered")
    widget.method_combo.setCurrentText("rcc")
    widget.run()
    qtbot.waitUntil(lambda: widget.run_button.isEnabled() and not widget.runner.busy, timeout=WAIT_MS)
    assert widget.result is not None, widget.status.text()
    assert _offset_between_nm(widget.corrected, sites) < TOL_COMMON_FRAME_NM
    assert "movie1 corrected render" in viewer.layers
