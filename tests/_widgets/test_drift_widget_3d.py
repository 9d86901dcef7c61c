"""Item 5: 3D data as (z, y, x) Points coloured by z, a z-coloured render, a "Correct z" control, z in the
trace; napari's 3D view shows them in depth and the 2D view shows every z, with the widget or File > Open alone."""

import numpy as np
from widget_harness import drift_widget, open_file, run_estimate, shown

from smlm_drift import drift_rmse_nm, read_localizations

#: The widget's RCC z trace against the injected axial drift (50 nm range, 13.3 nm RMS; 7.3 nm measured): the
#: compute tier's 3D tests hold the estimators to their own tolerances, this checks the widget passes z through
#: and corrects it (the error must also stay below this fraction of the uncorrected RMS).
TOL_Z_NM = 10.0
TOL_Z_FRACTION = 0.6


def test_3d_table_opens_as_zyx_points_coloured_by_z(make_napari_viewer, sim3d_file, sim3d):
    viewer = make_napari_viewer()
    render, points = open_file(viewer, sim3d_file["locs"])
    locs = sim3d.locs
    assert points.data.shape == (len(locs), 3) and points.ndim == 3
    np.testing.assert_allclose(points.data[:, 0], points.features["z_nm"])  # z first, as napari expects
    assert [str(u) for u in points.units] == ["nanometer"] * 3
    # colour by z: the lowest and the highest localization differ in colour, same-z ones do not
    z = points.features["z_nm"].to_numpy()
    low, high = np.argmin(z), np.argmax(z)
    assert not np.allclose(points.face_color[low], points.face_color[high])
    np.testing.assert_allclose(points.face_color, points.border_color)
    assert render.rgb and render.data.shape[-1] == 3  # the render is coloured by z too
    viewer.dims.ndisplay = 3  # the 3D view shows the points in depth
    assert viewer.dims.ndisplay == 3 and list(viewer.dims.displayed) == [0, 1, 2]


def test_2d_view_projects_every_z_once_the_widget_looks_at_it(make_napari_viewer, qtbot, sim3d_file, sim3d):
    viewer = make_napari_viewer()
    open_file(viewer, sim3d_file["locs"])
    drift_widget(viewer, qtbot)
    z = sim3d.locs.z_nm
    points = viewer.layers[-1]
    for where in (z.min(), z.max(), np.median(z)):  # dragging the z slider cuts nothing off
        viewer.dims.set_point(0, where)
        point = viewer.dims.point[0]
        assert point - viewer.dims.margin_left[0] <= z.min() and point + viewer.dims.margin_right[0] >= z.max()
        assert len(points._view_data) == len(z)


def test_file_open_alone_shows_every_z_and_keeps_it(make_napari_viewer, sim3d_file, tmp_path):
    """napari's reader without the dock (UX review: 9 of 3,672 localizations shown, those within 0.5 nm of the
    z slider): every localization in the 2D view wherever the slider is; z stays in the data and is saved."""
    viewer = make_napari_viewer()
    render, points = open_file(viewer, sim3d_file["locs"])
    z = points.features["z_nm"].to_numpy()
    np.testing.assert_array_equal(points.data[:, 0], z)  # z kept in the data, not projected away
    assert viewer.dims.ndisplay == 2
    for where in (z.min(), z.max(), np.median(z)):
        viewer.dims.set_point(0, where)
        assert len(points._view_data) == len(z), where
    path = tmp_path / "saved.csv"
    points.save(str(path), plugin="napari-smlm-drift")  # the writer gets z back
    np.testing.assert_allclose(read_localizations(path).z_nm, z, atol=1e-3)


def test_correct_z_control_drives_the_axial_estimate(make_napari_viewer, qtbot, sim3d_file, sim3d):
    viewer = make_napari_viewer()
    open_file(viewer, sim3d_file["locs"])
    widget = drift_widget(viewer, qtbot)
    assert shown(widget.correct_z) and widget.correct_z.value
    correction = run_estimate(qtbot, widget, "rcc")
    assert correction.result.axes == ("x", "y", "z")
    truth_z = sim3d.truth.drift.axis("z")
    rmse_z = drift_rmse_nm(correction.result, sim3d.truth.drift, axes=("z",))
    assert rmse_z < TOL_Z_NM and rmse_z < TOL_Z_FRACTION * truth_z.std()
    np.testing.assert_allclose(correction.corrected.z_nm,
                               sim3d.locs.z_nm - correction.result.at(sim3d.locs.frame, axes=("z",))[:, 0])
    corrected = viewer.layers[f"{correction.name} corrected"]
    np.testing.assert_allclose(corrected.data[:, 0], correction.corrected.z_nm)  # z of the Points corrected
    plot = widget.trace.plot
    assert len(plot.figure.axes) == 2 and "z" in plot.figure.axes[1].get_ylabel()  # z in the trace
    assert f"z {rmse_z:.2f} nm" in plot.figure.axes[0].get_title(loc="left") and f"z {rmse_z:.2f} nm" in widget.status.value
    widget.correct_z.value = False
    correction = run_estimate(qtbot, widget)
    assert correction.result.axes == ("x", "y")
    np.testing.assert_allclose(correction.corrected.z_nm, sim3d.locs.z_nm)  # z left as it is


def test_correct_z_is_on_for_every_method_and_hidden_for_2d(make_napari_viewer, qtbot, sim3d_file, sim_file, sim3d):
    viewer = make_napari_viewer()
    open_file(viewer, sim3d_file["locs"])
    widget = drift_widget(viewer, qtbot)
    widget.method.value = "smss-bayes"  # it estimated x and y only before issue 17; every method has z now
    assert widget.correct_z.enabled and "axial drift" in widget.correct_z.tooltip
    correction = run_estimate(qtbot, widget)
    assert correction.result.axes == ("x", "y", "z")
    assert not any("z is left as it is" in note for note in correction.notes)
    rmse_z = drift_rmse_nm(correction.result, sim3d.truth.drift, axes=("z",))
    assert rmse_z < TOL_Z_NM and rmse_z < TOL_Z_FRACTION * sim3d.truth.drift.axis("z").std()
    open_file(viewer, sim_file["locs"])
    assert widget.dataset.value == "sim_locs" and not shown(widget.correct_z)


def test_the_dims_slider_of_3d_data_says_it_is_z(make_napari_viewer, qtbot, sim3d_file, sim_file):
    """The one slider napari shows for a 3D table is its z (nm, in 1 nm steps), not frames: it is labelled so."""
    viewer = make_napari_viewer()
    open_file(viewer, sim3d_file["locs"])
    assert viewer.dims.axis_labels == ("z", "y", "x")
    (slider,) = [w for w in viewer.window._qt_viewer.dims.slider_widgets if not w.isHidden()]
    assert slider.axis_label.text() == "z"
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")  # the corrected layers and the links are labelled alike
    assert viewer.dims.axis_labels == ("z", "y", "x")
    assert all(layer.axis_labels[-2:] == ("y", "x") for layer in viewer.layers)
    flat = make_napari_viewer()
    open_file(flat, sim_file["locs"])
    assert flat.dims.axis_labels == ("y", "x")
