"""Writers under hostile conditions (issue 20 items 1-3, 11, 12): nothing lost, devices untouched, modes kept."""

import fcntl
import os
import shutil
import stat
import threading
import time

import numpy as np
import pytest
import yaml

from smlm_drift import DriftResult, read_drift_csv, read_localizations, write_localizations
from smlm_drift.errors import OutputPathError, OverwriteError
from smlm_drift.io import _atomic
from smlm_drift.io._atomic import STALE_TEMP_SECONDS, TEMP_PREFIX, folder_lock


@pytest.fixture
def csv_input(shared_data, tmp_path):
    src = tmp_path / "in.csv"
    shutil.copy(shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv", src)
    return src


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o027
    os.umask(old)


def _drift(first=0, n=240):
    frames = np.arange(first, first + n)
    return DriftResult(frames=frames, drift_nm=np.column_stack([frames * 0.1, -frames * 0.2]), method="test")


def _temporaries(folder):
    return sorted(name for name in os.listdir(folder) if name.startswith(TEMP_PREFIX))


# ------------------------------------------------------------------ item 1: no data loss through links
@pytest.mark.parametrize("link", ["symlink", "hardlink"])
def test_table_writer_refuses_the_source_through_links(csv_input, tmp_path, link):
    locs = read_localizations(csv_input)
    alias = tmp_path / "alias.csv"
    (os.symlink if link == "symlink" else os.link)(csv_input, alias)
    before = csv_input.read_bytes()
    with pytest.raises(OverwriteError, match=r"refusing to overwrite .*alias.csv'.*a file these localizations were "
                       r"read from; write to a new file or pass overwrite=True"):
        write_localizations(locs, alias)
    assert csv_input.read_bytes() == before


def test_drift_csv_never_replaces_a_file_that_is_not_a_drift_csv(csv_input, tmp_path):
    before = csv_input.read_bytes()
    drift = _drift()
    # issue: DriftResult.to_csv had no check; `estimate in.csv -o in.csv` replaced the localizations
    with pytest.raises(OverwriteError, match=r"refusing to replace .*in.csv' with a drift CSV: it holds something "
                       r"else \(first line 'hmm,frame,x \[nm\]"):
        drift.to_csv(csv_input)
    assert csv_input.read_bytes() == before
    target = tmp_path / "drift.csv"
    drift.to_csv(target)
    drift.replace(drift_nm=drift.drift_nm * 2).to_csv(target)  # an older drift file may be replaced
    np.testing.assert_allclose(read_drift_csv(target).drift_nm, drift.drift_nm * 2)
    drift.to_csv(csv_input, overwrite=True)
    assert read_drift_csv(csv_input).n_frames == 240


# ------------------------------------------------------------------ item 2: devices and pipes
def _read_fifo(path, sink):
    with open(path, "rb") as fh:
        sink.append(fh.read())


def test_text_output_to_a_pipe_is_written_in_place(small_table, tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=_read_fifo, args=(fifo, received))
    reader.start()
    write_localizations(small_table, fifo)
    reader.join(timeout=30)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)  # still the pipe: never renamed over
    assert received[0].decode().splitlines()[0].startswith('"frame","x [nm]"')
    assert len(received[0].decode().splitlines()) == len(small_table) + 1
    assert _temporaries(tmp_path) == []


def test_binary_output_to_a_pipe_is_refused(small_table, tmp_path):
    fifo = tmp_path / "pipe.hdf5"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError, match="is not a regular file; give a regular file path"):
        write_localizations(small_table, fifo)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert not (tmp_path / "pipe.yaml").exists() and _temporaries(tmp_path) == []


def test_symlinked_output_is_written_through(small_table, tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    os.symlink(real, link)
    write_localizations(small_table, link)
    assert os.path.islink(link) and len(read_localizations(real)) == len(small_table)


# ------------------------------------------------------------------ item 3: permissions
def test_new_files_follow_the_umask(small_table, tmp_path, umask_027):
    write_localizations(small_table, tmp_path / "new.csv")
    write_localizations(small_table, tmp_path / "new_locs.hdf5")
    _drift().to_csv(tmp_path / "drift.csv")
    for name in ("new.csv", "new_locs.hdf5", "new_locs.yaml", "drift.csv"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o666 & ~umask_027, name  # issue: always 0600


def test_replaced_files_keep_their_mode(small_table, tmp_path, umask_027):
    for name in ("t.csv", "t_locs.hdf5", "t_locs.yaml", "d.csv"):
        # the YAML an earlier Picasso output left (one of the user's own is refused: test_adversarial_cli)
        old = {"d.csv": "frame,x_nm,y_nm\n", "t_locs.yaml": "Pixelsize: 100.0\n"}.get(name, "old")
        (tmp_path / name).write_text(old)
        os.chmod(tmp_path / name, 0o604)
    write_localizations(small_table, tmp_path / "t.csv")
    write_localizations(small_table, tmp_path / "t_locs.hdf5")
    _drift().to_csv(tmp_path / "d.csv")
    for name in ("t.csv", "t_locs.hdf5", "t_locs.yaml", "d.csv"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o604, name  # issue: downgraded to 0600


# ------------------------------------------------------------------ item 11: the Picasso pair as one unit
def _old_pair(small_table, tmp_path):
    write_localizations(small_table, tmp_path / "p_locs.hdf5")
    return (tmp_path / "p_locs.hdf5").read_bytes(), (tmp_path / "p_locs.yaml").read_bytes()


def _failing_replace(monkeypatch, suffix):
    real = os.replace

    def replace(src, dst):
        if str(dst).endswith(suffix) and TEMP_PREFIX in os.path.basename(str(src)):
            raise OSError(f"rename of {dst} failed")
        return real(src, dst)

    monkeypatch.setattr(_atomic.os, "replace", replace)


@pytest.mark.parametrize("failing", [".hdf5", ".yaml"])
def test_failed_pair_write_leaves_the_old_pair(small_table, tmp_path, monkeypatch, failing):
    old_h5, old_yaml = _old_pair(small_table, tmp_path)
    _failing_replace(monkeypatch, failing)
    # issue: when the .hdf5 rename failed, the .yaml had already been replaced
    with pytest.raises(OSError, match="rename of"):
        write_localizations(small_table, tmp_path / "p_locs.hdf5", pixel_size_nm=160.0)
    assert (tmp_path / "p_locs.hdf5").read_bytes() == old_h5
    assert (tmp_path / "p_locs.yaml").read_bytes() == old_yaml
    assert _temporaries(tmp_path) == []
    monkeypatch.undo()
    assert read_localizations(tmp_path / "p_locs.hdf5").pixel_size_nm == 100.0


def test_failed_first_write_of_a_pair_leaves_nothing(small_table, tmp_path, monkeypatch):
    _failing_replace(monkeypatch, ".yaml")
    with pytest.raises(OSError, match="rename of"):
        write_localizations(small_table, tmp_path / "n_locs.hdf5")
    assert os.listdir(tmp_path) == []


def test_pair_renames_happen_under_the_folder_lock(small_table, tmp_path, monkeypatch):
    """Racing writers (issue: one's .hdf5 with the other's .yaml, a 1.6x wrong pixel size) are serialised
    by the folder lock held across both renames."""
    real = os.replace
    held = []

    def replace(src, dst):
        try:  # another writer asking for the lock now must not get it
            with folder_lock(str(tmp_path), blocking=False):
                held.append(False)
        except BlockingIOError:
            held.append(True)
        return real(src, dst)

    monkeypatch.setattr(_atomic.os, "replace", replace)
    write_localizations(small_table, tmp_path / "l_locs.hdf5")
    assert held == [True, True]


def test_lock_is_exclusive(tmp_path):
    with folder_lock(str(tmp_path)):
        fd = os.open(tmp_path, os.O_RDONLY)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)


# ------------------------------------------------------------------ item 12: leftovers
def test_stale_temporaries_of_ours_are_removed_on_the_next_write(small_table, tmp_path):
    old = time.time() - STALE_TEMP_SECONDS - 60
    for name in (f"{TEMP_PREFIX}killed.csv", "keep-me.csv", f"{TEMP_PREFIX}fresh.csv"):
        (tmp_path / name).write_text("x")
    os.utime(tmp_path / f"{TEMP_PREFIX}killed.csv", (old, old))
    os.utime(tmp_path / "keep-me.csv", (old, old))
    write_localizations(small_table, tmp_path / "out.csv")
    assert sorted(os.listdir(tmp_path)) == sorted([f"{TEMP_PREFIX}fresh.csv", "keep-me.csv", "out.csv"])


def test_yaml_of_a_written_pair_is_the_safe_dump(small_table, tmp_path):
    write_localizations(small_table, tmp_path / "y_locs.hdf5")
    docs = list(yaml.safe_load_all((tmp_path / "y_locs.yaml").read_text()))
    assert docs[0]["Pixelsize"] == 100.0
