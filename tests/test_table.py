import numpy as np
import pytest

from smlm_drift import LocalizationTable


def test_from_arrays_roles_and_units(small_table):
    t = small_table
    assert t.axes == ("x", "y")
    assert t.frame.dtype == np.int64
    assert t.frame_origin == 0
    assert set(t.extra_columns) == {"photons", "id"}
    assert np.all(t.uncertainty_nm >= 5)


def test_arrays_are_read_only(small_table):
    with pytest.raises(ValueError):
        small_table.x_nm[0] = 1.0
    with pytest.raises(ValueError):
        small_table.columns["photons"][0] = 1.0
    with pytest.raises(TypeError):
        small_table.columns["new"] = np.zeros(len(small_table))


def test_with_positions_returns_new_table_and_keeps_columns(small_table):
    moved = small_table.with_positions(x_nm=small_table.x_nm + 5, y_nm=small_table.y_nm - 3)
    np.testing.assert_allclose(moved.x_nm - small_table.x_nm, 5)
    np.testing.assert_allclose(moved.y_nm - small_table.y_nm, -3)
    np.testing.assert_array_equal(moved.columns["photons"], small_table.columns["photons"])
    assert list(moved.columns) == list(small_table.columns)


def test_with_positions_checks_shape(small_table):
    with pytest.raises(ValueError, match="x_nm must have shape"):
        small_table.with_positions(x_nm=[1.0], y_nm=small_table.y_nm)


def test_frames_must_be_whole_numbers():
    with pytest.raises(ValueError, match="whole numbers"):
        LocalizationTable.from_arrays(frame=[0, 1.5], x_nm=[0, 1], y_nm=[0, 1])


def test_take_and_dataframe(small_table):
    sub = small_table.take(small_table.frame < 10)
    assert len(sub) == int(np.sum(small_table.frame < 10))
    df = sub.to_dataframe()
    assert list(df.columns[:4]) == ["frame", "x_nm", "y_nm", "uncertainty_nm"]
    assert {"photons", "id"} <= set(df.columns)


def test_missing_role_rejected():
    with pytest.raises(ValueError, match="needs a 'y' column"):
        LocalizationTable(columns={"f": np.zeros(2), "a": np.zeros(2)}, roles={"frame": "f", "x": "a"}, scale_to_nm={})


def test_positions_are_column_major_copies(small_table):
    xy = small_table.positions_nm(("x", "y"))
    np.testing.assert_array_equal(xy, np.column_stack([small_table.x_nm, small_table.y_nm]))
    assert xy.flags.f_contiguous and xy.flags.writeable  # per-axis reductions read contiguous memory
    xy[:] = 0  # a copy: the table is not changed
    assert np.any(small_table.x_nm != 0)
    assert small_table.positions_nm(("x", "y"))[:0].shape == (0, 2)


def test_copies_of_a_position_in_other_units_move_with_it():
    """``metadata["position_copies"]``: a column holding x in camera pixels moves with x; others stay."""
    import numpy as np

    from smlm_drift import LocalizationTable

    x = np.array([100.0, 250.0, 400.0])
    locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=x, y_nm=[5.0, 6.0, 7.0],
                                         extra={"xpix": x / 100.0, "other": np.array([1.0, 2.0, 3.0])},
                                         metadata={"position_copies": {"xpix": ("x", 100.0)}})
    moved = locs.with_positions(x_nm=x - [0.0, 50.0, 100.0], y_nm=locs.y_nm - 1.0)
    np.testing.assert_allclose(moved.columns["xpix"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(moved.columns["other"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(locs.columns["xpix"], x / 100.0)  # the input is not modified
