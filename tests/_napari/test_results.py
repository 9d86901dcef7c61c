"""Result adapters (drift plot series, links, likelihood surface) without Qt."""

import numpy as np

from smlm_drift import DriftResult, LocalizationTable
from smlm_drift._napari.results import drift_series, likelihood_layer_data, links_layer_data


def test_drift_series_offsets_truth_and_uses_file_numbering():
    frames = np.arange(5)
    est = DriftResult(frames=frames, drift_nm=np.column_stack([frames * 1.0, -frames * 1.0]),
                      std_nm=np.ones((5, 2)), method="m", frame_origin=1)
    truth = DriftResult(frames=frames, drift_nm=np.column_stack([frames + 10.0, -frames + 3.0]))
    s = drift_series(est, truth=truth)
    np.testing.assert_array_equal(s.frames, frames + 1)
    np.testing.assert_allclose(s.truth_nm, est.drift_nm)  # same shape, offset removed
    np.testing.assert_allclose(s.upper_nm - s.lower_nm, 2.0)


def test_links_as_vectors_from_first_to_second():
    locs = LocalizationTable.from_arrays(frame=[0, 1, 1], x_nm=[0.0, 5.0, 100.0], y_nm=[0.0, 2.0, 50.0])
    data, kwargs, kind = links_layer_data(locs, np.array([[0, 1]]))
    assert kind == "vectors"
    np.testing.assert_allclose(data[0], [[0.0, 0.0], [2.0, 5.0]])  # (y, x) start, (dy, dx)
    assert list(kwargs["features"]["frame"]) == [0]


def test_rejected_links_are_marked_and_red():
    locs = LocalizationTable.from_arrays(frame=[0, 0, 1, 1], x_nm=[0.0, 50.0, 5.0, 900.0], y_nm=[0.0, 0.0, 2.0, 0.0])
    data, kwargs, _ = links_layer_data(locs, np.array([[0, 2], [1, 3]]), kept=np.array([True, False]))
    assert list(kwargs["features"]["rejected"]) == [False, True]
    np.testing.assert_allclose(kwargs["edge_color"][1], [1.0, 0.2, 0.2, 1.0])


def test_likelihood_surface_is_centred_on_zero_shift():
    surface = np.zeros((5, 5))
    surface[2, 2] = 3.0
    data, kwargs, kind = likelihood_layer_data(surface, step_nm=4.0)
    assert kind == "image" and data.max() == 0.0
    assert kwargs["translate"] == (-8.0, -8.0) and kwargs["scale"] == (4.0, 4.0)


def test_unmeasured_axes_are_the_all_zero_ones():
    from smlm_drift._napari.results import unmeasured_axes

    frames = np.arange(4)
    flat_xy = DriftResult(frames=frames, drift_nm=np.column_stack([np.zeros(4), np.zeros(4), frames * 2.0]),
                          axes=("x", "y", "z"))
    assert unmeasured_axes(flat_xy) == ("x", "y")
    moving = DriftResult(frames=frames, drift_nm=np.column_stack([frames * 1.0, -frames * 1.0]))
    assert unmeasured_axes(moving) == ()
    series = drift_series(flat_xy)
    assert series.unmeasured == ("x", "y") and series.rmse_nm is None
    truth = DriftResult(frames=frames, drift_nm=np.column_stack([frames * 1.0, frames * 0.0]))
    assert drift_series(moving, truth=truth).rmse_nm > 0


def test_the_stage_bumps_followed_are_in_the_series_in_the_files_numbering():
    frames = np.arange(10)
    est = DriftResult(frames=frames, drift_nm=np.zeros((10, 2)), method="plss-tracks", frame_origin=1,
                      parameters={"stage_bumps": [{"frame": 4, "size_nm": 40.0}]})
    assert drift_series(est).bump_frames == (5,)
    assert drift_series(est.replace(parameters={})).bump_frames == ()
