"""``correct_files``: bad files fail alone, outputs match the truth, resume, atomic writes, Dask."""

from __future__ import annotations

import os
import shutil
import sys
import time

import numpy as np
import pandas as pd
import pytest

from smlm_drift import LocalizationTable, drift_rmse_nm, read_drift_csv, read_localizations, write_localizations
from smlm_drift.batch import REPORT_COLUMNS, correct_files, records_to_dataframe
from smlm_drift.batch.inputs import plan_outputs
from smlm_drift.batch.job import FileJob, correct_one
from smlm_drift.batch.records import completed_record, read_file_report
from smlm_drift.drift import DriftResult

#: RCC on ~30 k DNA-PAINT-like localizations recovers the smooth drift to ~2 nm; a batch must not lose that.
TOL_BATCH_NM = 5.0


def _broken_files(folder):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "truncated.hdf5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 16)
    (folder / "empty.csv").write_text('"frame","x [nm]","y [nm]"\n')
    rng = np.random.default_rng(3)
    sparse = LocalizationTable.from_arrays(frame=np.arange(30), x_nm=rng.uniform(0, 1e4, 30),
                                           y_nm=rng.uniform(0, 1e4, 30))
    write_localizations(sparse, folder / "sparse.csv")
    return {"truncated.hdf5": "not a localization file", "empty.csv": "holds no localizations",
            "sparse.csv": "too sparse"}


def _check_against_truth(record, sim):
    drift = read_drift_csv(record.output.replace("_undrift.csv", "_undrift_drift.csv"), frame_origin=1)
    assert drift_rmse_nm(drift, sim.truth.drift) < TOL_BATCH_NM
    before = read_localizations(record.input)
    after = read_localizations(record.output)
    assert list(after.columns) == list(before.columns) and len(after) == len(before)
    np.testing.assert_allclose(after.x_nm, before.x_nm - drift.at(before.frame)[:, 0], atol=1e-3)


def test_local_batch_one_bad_file_fails_alone(copy_sims, sim_folder, tmp_path):
    _, sims = sim_folder
    copy_sims("in")
    expected_errors = _broken_files(tmp_path / "in")
    records = correct_files([tmp_path / "in"], tmp_path / "out", method="rcc", workers=2)

    by_name = {os.path.basename(r.input): r for r in records}
    for name, text in expected_errors.items():
        assert by_name[name].status == "error" and text in by_name[name].message, by_name[name]
        assert not os.path.exists(by_name[name].output)
    for name, sim in sims.items():
        record = by_name[name]
        assert record.status == "done" and record.method == "rcc" and record.n_localizations == len(sim.locs)
        _check_against_truth(record, sim)
    # the report on disk is the same table, one row per input, and names the local processes that ran the files
    report = pd.read_csv(tmp_path / "out" / "batch_report.csv", keep_default_na=False)
    assert tuple(report.columns) == REPORT_COLUMNS
    assert list(report["status"]) == [r.status for r in records]
    assert report["input"].tolist() == [r.input for r in records]
    frame = records_to_dataframe(records)
    assert frame["n_localizations"].dtype == "Int64" and frame["status"].tolist() == list(report["status"])
    pids = {r.worker.rsplit(":", 1)[1] for r in records if r.status == "done"}
    assert 1 <= len(pids) <= 2 and str(os.getpid()) not in pids  # run by the pool, not in this process


def test_resume_skips_finished_files_and_force_redoes_them(copy_sims, tmp_path):
    first, second = copy_sims("in", ["cell_0_locs.csv", "cell_1_locs.csv"])
    out = tmp_path / "out"
    records = correct_files([first, second], out, method="rcc", workers=1)
    assert [r.status for r in records] == ["done", "done"]
    outputs = [out / name for name in os.listdir(out) if name != "batch_report.csv"]
    assert len(outputs) == 6  # table, drift and report JSON of each
    stamps = [os.stat(p).st_mtime_ns for p in outputs]

    again = correct_files([first, second], out, method="rcc", workers=1)
    assert [r.status for r in again] == ["skipped", "skipped"]
    assert [r.n_localizations for r in again] == [r.n_localizations for r in records]  # carried from the first run
    assert [os.stat(p).st_mtime_ns for p in outputs] == stamps  # nothing rewritten

    newer = os.stat(second).st_mtime_ns + 10**9
    os.utime(second, ns=(newer, newer))  # the input changed after its outputs were written
    assert [r.status for r in correct_files([first, second], out, method="rcc", workers=1)] == ["skipped", "done"]
    # other settings redo finished files; force redoes a file finished with the very same settings
    assert [r.status for r in correct_files([first, second], out, method="rcc", workers=2,
                                            segment_frames=50)] == ["done", "done"]
    assert [r.status for r in correct_files([second], out, method="rcc", workers=1, segment_frames=50,
                                            force=True)] == ["done"]


def test_failure_while_writing_leaves_no_partial_outputs(copy_sims, tmp_path, monkeypatch):
    (path,) = copy_sims("in", ["cell_0_locs.csv"])
    (tmp_path / "out").mkdir()
    plan = plan_outputs([str(path)], tmp_path / "out")[0]
    job = FileJob(plan=plan, method="rcc")
    assert correct_one(job).status == "done"
    assert completed_record(plan, job.requested) is not None
    with open(plan.locs, "rb") as fh:
        first_output = fh.read()

    def disk_full(self, *args, **kwargs):  # noqa: ANN001
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(DriftResult, "to_csv", disk_full)
    stages = []
    record = correct_one(job, on_stage=stages.append)
    assert stages == ["read", "estimate", "write"]
    assert record.status == "error" and "No space left on device" in record.message
    # the rerun's corrected table had been written (atomically) before the drift failed: it is removed again, with
    # the earlier run's completion mark, so nothing claims to be complete and a resumed batch redoes the file
    assert not any(os.path.exists(p) for p in plan.outputs)
    assert not [n for n in os.listdir(tmp_path / "out") if n.startswith(".")]  # no temporary file left behind
    assert completed_record(plan, job.requested) is None
    monkeypatch.undo()
    assert correct_one(job).status == "done"
    with open(plan.locs, "rb") as fh:
        assert fh.read() == first_output


def test_batch_on_a_dask_local_cluster_names_its_workers(copy_sims, sim_folder, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, sims = sim_folder
    paths = copy_sims("in")
    (tmp_path / "in" / "b").mkdir()
    shutil.copy2(paths[0], tmp_path / "in" / "b" / "cell_0_locs.csv")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    with cluster, distributed.Client(cluster) as client:
        addresses = set(client.scheduler_info()["workers"])
        records = correct_files([tmp_path / "in"], tmp_path / "out", method="rcc", client=client)

        def interrupt(record):  # noqa: ANN001 - Ctrl-C as soon as the first file is back
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            correct_files([tmp_path / "in"], tmp_path / "stopped", method="rcc", client=client, force=True,
                          on_record=interrupt)
        deadline = time.monotonic() + 60
        while any(client.processing().values()) and time.monotonic() < deadline:  # the stopped tasks wind down
            time.sleep(0.1)
    stopped = pd.read_csv(tmp_path / "stopped" / "batch_report.csv")
    assert len(stopped) == 4 and "cancelled" in set(stopped["status"]) and "done" in set(stopped["status"])
    for _, row in stopped[stopped["status"] == "cancelled"].iterrows():  # a stopped task removed what it had written
        assert not os.path.exists(row["output"]) and not os.path.exists(row["output"][:-4] + "_report.json")
    assert [r.status for r in records] == ["done"] * 4
    assert {r.worker for r in records} == addresses  # both workers of the cluster ran files
    report = pd.read_csv(tmp_path / "out" / "batch_report.csv")
    assert set(report["worker"]) == addresses
    assert os.path.basename(records[-1].output) == "b__cell_0_locs_undrift.csv"  # same stem as in/cell_0_locs.csv
    _check_against_truth(records[0], sims["cell_0_locs.csv"])


def test_without_the_distributed_extra_the_error_names_it(monkeypatch, copy_sims, tmp_path):
    from smlm_drift.batch import connect

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now raises ImportError
    with pytest.raises(ImportError, match=r'pip install "napari-smlm-drift\[distributed\]"'):
        connect("tcp://127.0.0.1:8786")
    with pytest.raises(ImportError, match=r"napari-smlm-drift\[distributed\]"):
        correct_files(copy_sims("in", ["cell_0_locs.csv"]), tmp_path / "out", method="rcc", client=object())


def test_bad_settings_are_refused_before_any_work(copy_sims, tmp_path):
    paths = copy_sims("in", ["cell_0_locs.csv"])
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="need a named method"):
        correct_files(paths, out, segment_frames=50)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['bogus'\] for method 'rcc'"):
        correct_files(paths, out, method="rcc", bogus=1)
    with pytest.raises(ValueError, match="method must be 'auto' or one of"):
        correct_files(paths, out, method="nope")
    with pytest.raises(ValueError, match="workers must be a whole number >= 1, got 0"):
        correct_files(paths, out, workers=0)
    with pytest.raises(ValueError, match="pass one of the two"):
        correct_files(paths, out, workers=2, client=object())
    with pytest.raises(ValueError, match=r"unknown read option\(s\) \['pixel_nm'\]"):
        correct_files(paths, out, read_options={"pixel_nm": 100})
    with pytest.raises(ValueError, match="min_localizations must be a whole number >= 1"):
        correct_files(paths, out, min_localizations=0)
    assert not out.exists()


def test_generic_table_read_options_for_another_format_fail_that_file(copy_sims, tmp_path):
    """The batch reads through read_localizations: its columns given for ThunderSTORM files are refused per file
    (before: ignored, every file corrected on its own x [nm] without a word)."""
    (first,) = copy_sims("in", ["cell_0_locs.csv"])
    (record,) = correct_files([first], tmp_path / "out", method="rcc", workers=1,
                              read_options={"columns": {"frame": "frame", "x": "x2", "y": "y2"}})
    assert record.status == "error" and "only read for a generic table" in record.message, record


def test_an_output_folder_that_is_a_file_is_named(copy_sims, tmp_path):
    """``-o`` naming a file (or a folder below one) failed with the system's '[Errno 17] File exists: ...'."""
    from smlm_drift.errors import OutputPathError

    paths = copy_sims("in", ["cell_0_locs.csv"])
    existing = tmp_path / "results.csv"
    existing.write_text("keep me\n")
    with pytest.raises(OutputPathError, match=r"folder '.*results\.csv' \(out_dir, -o\) is a file, not a folder"):
        correct_files(paths, existing, method="rcc", workers=1)
    with pytest.raises(OutputPathError, match=r"cannot create the output folder '.*results\.csv/sub' \(out_dir, -o\)"):
        correct_files(paths, existing / "sub", method="rcc", workers=1)
    assert existing.read_text() == "keep me\n"


@pytest.mark.parametrize("text, message", [
    ("{not json", r"scheduler file '.*sched\.json' \(--scheduler\) is not JSON"),
    ('{"id": "Scheduler-1"}', r"scheduler file '.*sched\.json' \(--scheduler\) names no scheduler address \(its "
                              r"'address' is None\)"),
])
def test_a_scheduler_file_without_an_address_is_named(tmp_path, text, message):
    """dask.distributed failed on such a file with a bare AssertionError (the command line: 'internal error')."""
    pytest.importorskip("distributed")
    from smlm_drift.batch import connect

    path = tmp_path / "sched.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        connect(str(path))


def test_inputs_differing_only_in_extension_keep_their_own_drift(sim_folder, shared_data, tmp_path):
    """``cell.csv`` and ``cell.hdf5`` of one folder both wrote ``cell_undrift_drift.csv`` and
    ``cell_undrift_report.json``: both said ``done`` but one drift was lost, and every rerun redid the loser."""
    source, sims = sim_folder
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy2(source / "cell_0_locs.csv", folder / "cell.csv")
    picasso = shared_data / "picasso-testdata"
    shutil.copy2(picasso / "testdata_locs.hdf5", folder / "cell.hdf5")
    shutil.copy2(picasso / "testdata_locs.yaml", folder / "cell.yaml")
    out = tmp_path / "out"
    records = correct_files([folder], out, method="rcc", workers=2)
    assert [r.status for r in records] == ["done", "done"]
    assert sorted(os.listdir(out)) == ["batch_report.csv", "cell_csv_undrift.csv", "cell_csv_undrift_drift.csv",
                                       "cell_csv_undrift_report.json", "cell_hdf5_undrift.hdf5",
                                       "cell_hdf5_undrift.yaml", "cell_hdf5_undrift_drift.csv",
                                       "cell_hdf5_undrift_report.json"]
    _check_against_truth(records[0], sims["cell_0_locs.csv"])  # the CSV's own drift, not the HDF5's
    for plan in plan_outputs([r.input for r in records], out):
        assert read_file_report(plan.report_json)["input"] == plan.input
    assert [r.status for r in correct_files([folder], out, method="rcc", workers=2)] == ["skipped", "skipped"]
