"""Readers checked against the real files in ../shared/data (counts, ranges, units, frame numbering)."""

import numpy as np
import pytest

from smlm_drift import detect_format, read_localizations

# file -> (format, n_locs, first frame, last frame in the file's own numbering, has z)
EXPECTED = {
    "picasso-testdata/testdata_locs.hdf5": ("picasso", 564, 11, 990, False),
    "picasso-sample-origami-sim/raw_movie_locs.hdf5": ("picasso", 2399, 2, 4979, False),
    "picasso-sample-origami-sim/raw_movie_locs_picked.hdf5": ("picasso", 2378, 2, 4979, False),
    "thunderstorm-3d-leterrier/ThunderSTORM_TS3D.csv": ("thunderstorm", 11195, 1, 25000, True),
    "locan-format-examples/Thunderstorm_dstorm_data.csv": ("thunderstorm", 19, 2001, 2001, False),
    "locan-format-examples/smap_dstorm_data.mat": ("smap", 4884, 1, 1001, True),
    "locan-format-examples/decode_dstorm_data.h5": ("decode", 96, 294, 19552, True),
    "locan-format-examples/Nanoimager_dstorm_data.csv": ("nanoimager", 14, None, None, False),
    "locan-format-examples/Elyra_dstorm_data.txt": ("elyra", 15, 1, 1, False),
    "locan-format-examples/rapidSTORM_dstorm_data.txt": ("rapidstorm", 14, 0, 0, False),
    "locan-format-examples/SMLM_dstorm_data.smlm": ("smlm", 10, 0, 0, False),
    "beads-cage-drift-tang2024/bead_locs_3.csv": ("thunderstorm", 4960, 1, 240, False),
    "smlm2013-groundtruth-frame/tubulins1_00020.csv": ("epfl", None, 20, 20, True),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_counts_frames_and_format(shared_data, name):
    fmt, n, first, last, has_z = EXPECTED[name]
    path = shared_data / name
    assert detect_format(path) == fmt
    locs = read_localizations(path)
    if n is not None:
        assert len(locs) == n
    if first is not None:
        assert locs.first_frame + locs.frame_origin == first
        assert locs.last_frame + locs.frame_origin == last
    assert locs.has_z == has_z
    assert np.all(np.isfinite(locs.x_nm)) and np.all(np.isfinite(locs.y_nm))


def test_epfl_count_matches_lines(shared_data):
    path = shared_data / "smlm2013-groundtruth-frame/tubulins1_00020.csv"
    n_lines = sum(1 for line in path.read_text().splitlines()[1:] if line.strip())
    locs = read_localizations(path)
    assert len(locs) == n_lines
    first = path.read_text().splitlines()[1].split(",")
    assert locs.x_nm[0] == pytest.approx(float(first[2]))
    assert locs.z_nm[0] == pytest.approx(float(first[4]))


def test_picasso_units_use_last_yaml_pixelsize(shared_data):
    import h5py

    path = shared_data / "picasso-testdata/testdata_locs.hdf5"
    locs = read_localizations(path)
    # first YAML document says Camera.Pixelsize 160, the Localize document Pixelsize 130: the last wins
    assert locs.pixel_size_nm == 130.0
    raw = h5py.File(path)["locs"][...]
    np.testing.assert_allclose(locs.x_nm, raw["x"].astype(float) * 130.0)
    np.testing.assert_allclose(locs.uncertainty_nm, np.sqrt((raw["lpx"] ** 2 + raw["lpy"] ** 2) / 2) * 130, rtol=1e-6)
    assert locs.frame_count == 1000  # 'Frames' from the YAML
    assert locs.x_nm.max() < 32 * 130  # 32 px field of view


def test_picasso_pixel_size_override(shared_data):
    locs = read_localizations(shared_data / "picasso-testdata/testdata_locs.hdf5", pixel_size_nm=160)
    assert locs.pixel_size_nm == 160
    assert locs.x_nm.max() > 31 * 130


def test_thunderstorm_3d_columns_and_units(shared_data):
    locs = read_localizations(shared_data / "thunderstorm-3d-leterrier/ThunderSTORM_TS3D.csv")
    assert locs.roles["uncertainty"] == "uncertainty_xy [nm]"
    assert -341 < locs.z_nm.min() < -339 and 263 < locs.z_nm.max() < 265
    assert 0.9 < locs.uncertainty_nm.min() and locs.uncertainty_nm.max() < 11.1
    assert len(locs.columns) == 12
    assert 4800 < np.ptp(locs.x_nm) < 5100


def test_smap_metadata(shared_data):
    locs = read_localizations(shared_data / "locan-format-examples/smap_dstorm_data.mat")
    assert locs.pixel_size_nm == pytest.approx(104.0)
    assert locs.n_frames == 1000
    assert locs.roles["uncertainty"] == "locprecnm"


def test_smap_pixel_positions_move_with_the_correction(shared_data, tmp_path):
    """SMAP keeps the positions in camera pixels too (xpix = xnm / 104 nm): a corrected table whose xpix, ypix
    kept the drift disagreed with its own xnm by up to 2 µm (QA finding)."""
    from smlm_drift import DriftResult, apply_drift, write_localizations

    locs = read_localizations(shared_data / "locan-format-examples/smap_dstorm_data.mat")
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    ramp = np.column_stack([np.linspace(0, 900, len(frames)), np.linspace(0, -450, len(frames))])
    with pytest.warns(UserWarning, match="the drift has no z"):  # the file has z: said to stay as it is
        corrected = apply_drift(locs, DriftResult(frames=frames, drift_nm=ramp, axes=("x", "y")))
    for px, nm in (("xpix", "xnm"), ("ypix", "ynm")):
        before, after = locs.columns, corrected.columns
        np.testing.assert_allclose(after[px] * 104.0, after[nm], atol=0.01)  # float32 columns, nm
        assert np.abs(after[px] - before[px]).max() > 4  # the ramp's 450-900 nm: they did move
        assert after[px].dtype == before[px].dtype
    write_localizations(corrected, tmp_path / "c.csv")
    back = read_localizations(tmp_path / "c.csv")
    np.testing.assert_allclose(back.columns["xpix"] * 104.0, back.x_nm, atol=0.01)


def test_decode_pixel_units(shared_data):
    import h5py

    path = shared_data / "locan-format-examples/decode_dstorm_data.h5"
    locs = read_localizations(path)
    xyz = h5py.File(path)["data/xyz"][...]
    np.testing.assert_allclose(locs.x_nm, xyz[:, 0] * 127.0, rtol=1e-6)
    np.testing.assert_allclose(locs.y_nm, xyz[:, 1] * 117.0, rtol=1e-6)
    np.testing.assert_allclose(locs.z_nm, xyz[:, 2], rtol=1e-6)


def test_quoted_whole_header_line(shared_data):
    locs = read_localizations(shared_data / "locan-format-examples/Thunderstorm_dstorm_data.csv")
    assert list(locs.columns)[:3] == ["id", "frame", "x [nm]"]
    assert locs.roles["uncertainty"] == "uncertainty [nm]"


def test_beads_file_keeps_empty_column(shared_data):
    locs = read_localizations(shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv")
    import pandas as pd

    assert "hmm" in locs.columns
    hmm = locs.columns["hmm"]
    assert pd.isna(hmm).sum() == 3880
    assert set(hmm[~pd.isna(hmm)]) == {"1"}  # integers with empty cells: kept as written, not as 1.0


def test_file_without_frames(shared_data):
    path = shared_data / "beads-cage-drift-tang2024/5.csv"
    with pytest.raises(ValueError, match="no 'frame' column"):
        read_localizations(path)
    locs = read_localizations(path, missing_frames="row")
    assert len(locs) == 59 and locs.last_frame == 58
