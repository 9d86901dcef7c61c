"""``smlm-drift estimate`` / ``correct``: the CSV contract, file numbering, no lost columns."""

import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from smlm_drift import drift_rmse_nm, read_drift_csv, read_localizations
from smlm_drift.cli.main import main
from smlm_drift.estimators import METHODS
from smlm_drift.estimators.options import text_options
from smlm_drift.simulate import simulate

TOL_CLI_NM = 5.0


@pytest.fixture(scope="module")
def sim_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim")
    sim = simulate(n_frames=2000, locs_per_frame=30, drift="smooth", drift_max_nm=150, rng=21)
    paths = sim.write(folder / "s")
    return sim, paths


def test_estimate_writes_contract_csv(sim_files, tmp_path):
    sim, paths = sim_files
    out = tmp_path / "drift.csv"
    assert main(["estimate", paths["locs"], "-o", str(out), "--quiet", "--method", "rcc", "--segment-frames", "100"]) == 0
    assert out.read_text().splitlines()[0] == "# smlm-drift drift; frame_origin=1"
    df = pd.read_csv(out, comment="#")
    assert list(df.columns) == ["frame", "x_nm", "y_nm"]
    locs = read_localizations(paths["locs"])
    # one row per frame from the input's first to last frame, in the file's own numbering (ThunderSTORM: from 1)
    np.testing.assert_array_equal(df["frame"], np.arange(locs.first_frame, locs.last_frame + 1) + 1)
    drift = read_drift_csv(out, frame_origin=1)
    assert drift_rmse_nm(drift, sim.truth.drift) < TOL_CLI_NM


def test_correct_with_method_keeps_columns(sim_files, tmp_path, capsys):
    sim, paths = sim_files
    out = tmp_path / "corrected.csv"
    assert main(["correct", paths["locs"], "-o", str(out), "--method", "rcc", "--save-drift", str(tmp_path / "d.csv")]) == 0
    before = read_localizations(paths["locs"])
    after = read_localizations(out)
    assert list(after.columns) == list(before.columns) and len(after) == len(before)
    np.testing.assert_array_equal(after.columns["site"], before.columns["site"])
    # the corrected positions scatter around the sites (up to a global offset)
    residual = after.positions_nm() - sim.truth.sites_nm[sim.truth.site]
    assert np.std(residual - residual.mean(axis=0), axis=0).max() < 12.0
    assert "corrected" in capsys.readouterr().out


def test_correct_with_drift_file_and_picasso_output(sim_files, tmp_path):
    sim, paths = sim_files
    assert main(["correct", paths["locs"], "-o", str(tmp_path / "c_locs.hdf5"), "--drift", paths["drift"], "--quiet",
                 "--pixel-size-nm", "100"]) == 0
    corrected = read_localizations(tmp_path / "c_locs.hdf5")
    expected = sim.locs.x_nm - sim.truth.drift.drift_nm[sim.locs.frame, 0]
    np.testing.assert_allclose(corrected.x_nm, expected, atol=1e-2)  # float32 camera pixels


def test_many_warnings_of_one_kind_are_printed_a_few_times_and_counted(sim_files, tmp_path, capsys):
    """DCC on 1-frame segments merges most of them, each with a warning of its own frames: the first
    WARNINGS_PER_KIND are printed, the rest counted on one line."""
    from smlm_drift.cli.main import WARNINGS_PER_KIND

    _, paths = sim_files
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "x.csv"), "--method", "dcc", "--segment-frames",
                 "1", "--quiet"]) == 0
    lines = capsys.readouterr().err.splitlines()
    merged = [line for line in lines if line.startswith("smlm-drift: warning: segment of frames")]
    assert len(merged) == WARNINGS_PER_KIND
    counted = [line for line in lines if "more like that ('segment of frames #..# had only #" in line]
    assert len(counted) == 1
    more = int(re.search(r"\.\.\. and ([\d,]+) more", counted[0]).group(1).replace(",", ""))
    assert more > 10


def test_errors(sim_files, tmp_path, capsys):
    _, paths = sim_files
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "x.csv"), "--method", "rcc", "--bogus", "1"]) == 1
    assert "--bogus is not an option of method 'rcc'" in capsys.readouterr().err
    # without --method, auto's choice: the error says which method auto chose, why, and where the option belongs
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "x.csv"), "--rmax-nm", "20"]) == 1
    err = capsys.readouterr().err
    assert re.search(r"--method auto chose [a-z-]+ \(.+\), and --rmax-nm is not one of its options; it is an "
                     r"option of rcc: pass --method rcc", err), err
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "x.csv"), "--method", "rcc", "--segment-frames",
                 "x"]) == 1
    assert "expected a whole number" in capsys.readouterr().err
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "x.csv"), "--method", "rcc", "--segment-frames",
                 "0"]) == 1
    assert "--segment-frames must be >= 1 frames, got '0'" in capsys.readouterr().err
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "x.csv"), "--method", "rcc", "--max-drift-nm",
                 "inf"]) == 1
    assert "--max-drift-nm must be a finite number >= 1 nm, got 'inf'" in capsys.readouterr().err
    # --extrapolate extends a drift file: without one there is nothing to extend (it was ignored)
    assert main(["correct", paths["locs"], "-o", str(tmp_path / "c.csv"), "--extrapolate", "hold", "--quiet"]) == 1
    assert "--extrapolate hold extends a drift file that covers only part of the frames" in capsys.readouterr().err
    assert not (tmp_path / "c.csv").exists()
    assert main(["correct", paths["locs"], "-o", str(tmp_path / "c.csv"), "--drift", paths["drift"]]) == 0
    assert f"localizations with the drift of {paths['drift']} -> " in capsys.readouterr().out  # not "with file"
    assert main(["correct", paths["locs"], "-o", paths["locs"], "--drift", paths["drift"]]) == 1
    assert "refusing to overwrite" in capsys.readouterr().err
    assert main(["correct", paths["locs"], "-o", str(tmp_path / "y.csv"), "--drift", paths["drift"], "--render-nm", "3"]) == 1
    assert "cannot be combined with --drift" in capsys.readouterr().err


REPORT_KEYS = {"method", "auto_reason", "seconds", "n_localizations", "n_frames", "localizations_per_frame",
               "rmse_estimate_nm", "mean_std_nm", "frc_resolution_nm", "warnings"}


def test_estimate_report_json_and_two_line_summary(sim_files, tmp_path, capsys):
    import json

    sim, paths = sim_files
    report = tmp_path / "report.json"
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "d.csv"), "--report", str(report)]) == 0
    content = json.loads(report.read_text())
    assert REPORT_KEYS <= set(content)
    assert content["n_localizations"] == len(sim.locs)
    # with a report, auto runs plss-tracks and smss-bayes and combines them by their split-half errors
    assert content["method"] == "smss-bayes + plss-tracks"
    assert "split-half errors" in content["auto_reason"]
    assert "plss-tracks" in content["auto_reason"] and "smss-bayes" in content["auto_reason"]
    drift = read_drift_csv(tmp_path / "d.csv", frame_origin=1)
    true_rmse = drift_rmse_nm(drift, sim.truth.drift)
    assert 0.5 <= content["rmse_estimate_nm"] / true_rmse <= 2.0
    assert set(content["frc_resolution_nm"]) == {"before", "after"}
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-2].startswith(content["method"]) and lines[-1].startswith("estimated error")


def test_correct_report_needs_an_estimate(sim_files, tmp_path):
    sim, paths = sim_files
    code = main(["correct", paths["locs"], "-o", str(tmp_path / "c.csv"), "--drift", paths["drift"],
                 "--report", str(tmp_path / "r.json")])
    assert code == 1
    assert not (tmp_path / "r.json").exists()


def test_estimate_refuses_data_on_which_any_drift_is_noise(tmp_path, capsys):
    sparse = simulate(n_frames=10_000, locs_per_frame=0.01, rng=2)  # ~100 localizations over 10,000 frames
    paths = sparse.write(tmp_path / "sparse")
    out = tmp_path / "d.csv"
    assert main(["estimate", paths["locs"], "-o", str(out), "--report", str(tmp_path / "r.json")]) == 1
    assert "no structure is seen twice" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "r.json").exists()


def test_a_stage_bump_is_named_in_the_file_numbering(tmp_path, capsys):
    from smlm_drift.simulate.confounders import add_confounders

    clean = simulate(structure="clusters", n_clusters=80, sites_per_cluster=8, field_nm=8000, n_frames=3000,
                     locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=150, rng=21)
    sim = add_confounders(clean, n_bumps=1, bump_nm=40.0, rng=22)
    steps = np.linalg.norm(np.diff(sim.truth.drift.drift_nm[:, :2], axis=0), axis=1)
    into = int(np.argmax(steps) + 1)  # 0-based: the first frame after the bump
    paths = sim.write(tmp_path / "bumped")  # ThunderSTORM CSV: frames from 1
    assert main(["estimate", paths["locs"], "-o", str(tmp_path / "d.csv"), "--method", "plss-tracks"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith(f"stage bump followed at frame {into + 1} (")


def test_rcc_from_the_command_line_loads_only_what_it_runs(sim_files, tmp_path):
    # the start-up of `estimate --method rcc` imported every estimator and numba (0.5 s of the 0.9 M
    # DNA-PAINT run's ~4 s); the state-space families and compiled code now load only when they run, and so
    # do the HDF5 and YAML libraries of other formats
    _, paths = sim_files
    code = ("import sys; from smlm_drift.cli.main import main; "
            f"rc = main(['estimate', {str(paths['locs'])!r}, '-o', {str(tmp_path / 'd.csv')!r}, '--method', 'rcc', "
            "'--quiet']); "
            "print(rc, sorted(m for m in ('numba', 'smlm_drift.estimators.plss', 'smlm_drift.estimators.smss', "
            "'smlm_drift.estimators.auto', 'h5py', 'yaml') "
            "if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "0 []", proc.stderr


def test_estimate_help_lists_every_methods_options(capsys):
    with pytest.raises(SystemExit):
        main(["estimate", "--help"])
    text = "".join(capsys.readouterr().out.split())  # argparse wraps the description, also at hyphens
    for method in METHODS:
        assert f"{method}:--" in text
        for option in text_options(method):
            assert f"--{option.name.replace('_', '-')}" in text


def test_picasso_output_without_a_pixel_size_is_refused_before_the_estimate(sim_files, tmp_path, capsys,
                                                                          monkeypatch):
    """A table in nm written as Picasso (.hdf5) needs a pixel size: that was found out only when writing, after
    an estimate that may take minutes."""
    from smlm_drift.cli import estimate_commands

    def no_estimate(*args, **kwargs):
        raise AssertionError("the estimate ran although its output cannot be written")

    monkeypatch.setattr(estimate_commands, "_estimate", no_estimate)
    sim, paths = sim_files
    out = tmp_path / "c_locs.hdf5"
    assert main(["correct", paths["locs"], "-o", str(out), "--method", "rcc", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "Picasso files store camera pixels" in err and "--pixel-size-nm N" in err and "c_locs.hdf5" in err
    assert not out.exists()
