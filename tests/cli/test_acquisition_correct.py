"""``smlm-drift correct FILE1 FILE2 ... --acquisition``: files in, one frame of reference out."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smlm_drift import LocalizationTable, read_localizations, write_localizations
from smlm_drift.cli.main import main
from smlm_drift.simulate import simulate_preset

PART_FRAMES = 800
#: Stage move between the two movies (nm).
STAGE_OFFSET_NM = np.array([260.0, -140.0])
#: The two corrected files sit on the same sites within this (nm): RCC estimates good to ~2 nm.
TOL_COMMON_FRAME_NM = 3.0


@pytest.fixture(scope="module")
def two_movies(tmp_path_factory):
    folder = tmp_path_factory.mktemp("acq")
    sim = simulate_preset("dna-paint", n_frames=2 * PART_FRAMES, rng=11)
    table = sim.table_with_truth()
    paths = []
    for i in range(2):
        rows = (table.frame >= i * PART_FRAMES) & (table.frame < (i + 1) * PART_FRAMES)
        shift = STAGE_OFFSET_NM * i
        part = LocalizationTable.from_arrays(
            frame=table.frame[rows] - i * PART_FRAMES, x_nm=table.x_nm[rows] + shift[0],
            y_nm=table.y_nm[rows] + shift[1], uncertainty_nm=table.uncertainty_nm[rows],
            extra={"site": table.columns["site"][rows]}, n_frames=PART_FRAMES)
        paths.append(folder / "day1" / f"movie{i}.csv")
        paths[-1].parent.mkdir(exist_ok=True)
        write_localizations(part, paths[-1])
    return sim, paths


def test_registered_files_land_on_the_same_sites(two_movies, tmp_path, capsys):
    sim, paths = two_movies
    out = tmp_path / "out"
    assert main(["correct", *map(str, paths), "--acquisition", "registered", "-o", str(out), "--method", "rcc"]) == 0
    assert "registered acquisition of 2 files" in capsys.readouterr().out
    means = []
    for i in range(2):
        corrected = read_localizations(out / f"movie{i}_undrift.csv")
        assert len(corrected) == len(read_localizations(paths[i]))  # every row and column kept
        sites = sim.truth.sites_nm[corrected.columns["site"].astype(int)]
        means.append(np.mean(corrected.positions_nm(("x", "y")) - sites, axis=0))
        assert (out / f"movie{i}_undrift_drift.csv").exists()
    assert np.abs(means[1] - means[0]).max() < TOL_COMMON_FRAME_NM
    report = json.loads((out / "acquisition_report.json").read_text())
    assert report["mode"] == "registered" and len(report["offsets_nm"]) == 2


def test_several_files_need_a_mode(two_movies, tmp_path, capsys):
    _, paths = two_movies
    assert main(["correct", *map(str, paths), "-o", str(tmp_path / "out")]) == 1
    assert "--acquisition continuous" in capsys.readouterr().err
    assert main(["correct", str(paths[0]), "--acquisition", "continuous", "-o", str(tmp_path / "out")]) == 1
    assert "needs at least two input files" in capsys.readouterr().err
    assert main(["correct", *map(str, paths), "--acquisition", "continuous", "-o", str(tmp_path / "o"),
                 "--save-drift", "d.csv"]) == 1
    assert "--save-drift apply to one file" in capsys.readouterr().err


def test_an_output_folder_that_is_a_file_is_refused_before_the_estimate(two_movies, tmp_path, capsys, monkeypatch):
    """``-o`` naming a file failed after the estimate, with the system's '[Errno 17] File exists: ...'."""
    import smlm_drift.acquisitions

    def no_estimate(*args, **kwargs):
        raise AssertionError("the estimate ran although its outputs cannot be written")

    monkeypatch.setattr(smlm_drift.acquisitions, "estimate_acquisition_drift", no_estimate)
    _, paths = two_movies
    existing = tmp_path / "results.csv"
    existing.write_text("keep me\n")
    argv = ["correct", *map(str, paths), "--acquisition", "continuous", "-o", str(existing), "--method", "rcc"]
    assert main(argv) == 1
    assert "results.csv' (out_dir, -o) is a file, not a folder" in capsys.readouterr().err
    assert existing.read_text() == "keep me\n"
