"""Readers fuzzed with generated tables and byte-level corruption: a table or our clear error, nothing else."""

import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smlm_drift import LocalizationFileError, read_localizations

ALLOWED = (LocalizationFileError, FileNotFoundError)
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(repr),
    st.integers(-5, 10**6).map(str),
    st.sampled_from(["", "abc", "1e400", "--", "nan", " 3 ", '"7"', "1,2", "\t"]),
)
header = st.lists(st.sampled_from(['"frame"', '"x [nm]"', '"y [nm]"', '"z [nm]"', '"uncertainty [nm]"', "id",
                                   '"x [px]"', "intensity", "frame", "x [nm]"]), min_size=0, max_size=6)


@FUZZ
@given(names=header, rows=st.lists(st.lists(cell, min_size=0, max_size=7), max_size=15))
def test_generated_thunderstorm_tables(tmp_path, names, rows):
    path = tmp_path / "fuzz.csv"
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    try:
        locs = read_localizations(path)
    except ALLOWED:
        return
    assert len(locs) > 0 and np.all(np.isfinite(locs.x_nm)) and np.all(locs.frame >= 0)


@FUZZ
@given(data=st.binary(max_size=400), ext=st.sampled_from([".csv", ".txt", ".hdf5", ".h5", ".mat", ".smlm"]))
def test_random_bytes(tmp_path, data, ext):
    path = tmp_path / f"junk{ext}"
    path.write_bytes(data)
    try:
        read_localizations(path)
    except ALLOWED:
        pass


@pytest.mark.parametrize("name", ["picasso-testdata/testdata_locs.hdf5", "locan-format-examples/smap_dstorm_data.mat",
                                  "locan-format-examples/decode_dstorm_data.h5"])
def test_truncated_and_flipped_hdf5(shared_data, tmp_path, name):
    src = shared_data / name
    raw = src.read_bytes()
    rng = np.random.default_rng(0)
    yaml = src.with_suffix(".yaml")
    for trial in range(12):
        target = tmp_path / f"t{trial}_locs{src.suffix}"
        if yaml.exists():
            shutil.copy(yaml, target.with_suffix(".yaml"))
        if trial < 6:
            cut = int(len(raw) * rng.uniform(0.05, 0.95))
            target.write_bytes(raw[:cut])
        else:
            data = bytearray(raw)
            for pos in rng.integers(0, len(data), 40):
                data[pos] ^= 0xFF
            target.write_bytes(bytes(data))
        try:
            read_localizations(target)
        except ALLOWED:
            pass


def test_wrong_yaml_types(shared_data, tmp_path):
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.hdf5", tmp_path / "w_locs.hdf5")
    for text in ("- 1\n- 2\n", "Pixelsize: abc\n", "Pixelsize: -3\n", ":::\n"):
        (tmp_path / "w_locs.yaml").write_text(text)
        with pytest.raises(LocalizationFileError):
            read_localizations(tmp_path / "w_locs.hdf5")


def test_header_only_and_mixed_types(tmp_path):
    path = tmp_path / "h.csv"
    path.write_text('"frame","x [nm]","y [nm]"\n')
    with pytest.raises(LocalizationFileError, match="no localizations"):
        read_localizations(path)
    path.write_text('"frame","x [nm]","y [nm]"\n1,2,3\nx,2,3\n')
    with pytest.raises(LocalizationFileError, match="line 3, column 'frame'"):
        read_localizations(path)


def test_pixels_read_as_nm_are_flagged(tmp_path):
    path = tmp_path / "px.csv"
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 32, 200), rng.uniform(0, 32, 200)
    path.write_text('"frame","x [nm]","y [nm]","uncertainty [nm]"\n' +
                    "".join(f"{i // 10 + 1},{a},{b},0.02\n" for i, (a, b) in enumerate(zip(x, y))))
    with pytest.warns(UserWarning, match="probably camera pixels"):
        read_localizations(path)
