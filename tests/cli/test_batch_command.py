"""``smlm-drift batch``: exit codes, messages, Ctrl-C and a killed batch (real subprocesses)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from smlm_drift import read_localizations
from smlm_drift.cli.main import main
from smlm_drift.simulate import simulate_preset

#: Files in the interrupted batches: enough that some are still queued when the first one has finished.
N_INTERRUPT_FILES = 5
#: Frames of each file of the interrupted batches: rcc takes about a second per file here (with 1,000 frames
#: the whole batch once finished before the interrupt arrived on a loaded machine).
INTERRUPT_FRAMES = 8000
#: Longest wait for a batch subprocess to reach a state or to end (seconds; a shared 2-core machine is slow).
WAIT_SECONDS = 120.0


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli_batch")
    for seed in range(N_INTERRUPT_FILES):
        simulate_preset("dna-paint", n_frames=1000, rng=seed).write(folder / f"fov{seed}")
    return folder


@pytest.fixture(scope="module")
def slow_dir(tmp_path_factory):
    """Files that take a few seconds each (so a batch is still running when the test interrupts it)."""
    folder = tmp_path_factory.mktemp("cli_batch_slow")
    for seed in range(N_INTERRUPT_FILES):
        simulate_preset("dna-paint", n_frames=INTERRUPT_FRAMES, rng=seed).write(folder / f"fov{seed}")
    return folder


def _inputs(folder, n):
    return [str(folder / f"fov{i}_locs.csv") for i in range(n)]


def test_exit_code_one_when_every_file_was_ignored(tmp_path, capsys):
    # a folder of other files: each is ignored with its reason, and the batch says that nothing was corrected
    # (before: exit 0 and "2 inputs: 2 ignored")
    folder = tmp_path / "plate"
    folder.mkdir()
    (folder / "notes.csv").write_text("a lab note, not a table\n")
    (folder / "settings.csv").write_text("exposure,gain\n100,2\n")
    assert main(["batch", str(folder), "-o", str(tmp_path / "out"), "--method", "rcc"]) == 1
    captured = capsys.readouterr()
    assert "2 inputs: 2 ignored" in captured.out
    assert "none of the 2 files is a localization table" in captured.err and "batch_report.csv" in captured.err
    report = pd.read_csv(tmp_path / "out" / "batch_report.csv")
    assert sorted(report["status"]) == ["ignored", "ignored"]


def test_an_empty_table_in_a_folder_fails_the_batch(sim_dir, tmp_path, capsys):
    # a 0-byte .csv found in a folder was "ignored" (not a localization table ... is empty) with exit 0, while a
    # 0-byte .hdf5 of the same folder, or the same file named, was an error (exit 1)
    folder = tmp_path / "plate"
    folder.mkdir()
    (folder / "fov0_locs.csv").write_bytes((sim_dir / "fov0_locs.csv").read_bytes())
    (folder / "interrupted.csv").write_bytes(b"")
    (folder / "settings.csv").write_text("exposure,gain\n100,2\n")  # another kind of table: still ignored
    argv = ["batch", str(folder), "-o", str(tmp_path / "out"), "--method", "rcc", "--segment-frames", "100"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "3 inputs: 1 done, 1 error, 1 ignored" in captured.out
    assert "interrupted.csv" in captured.err and "is empty (0 bytes)" in captured.err
    report = pd.read_csv(tmp_path / "out" / "batch_report.csv").set_index("input")
    assert report.loc[str(folder / "interrupted.csv"), "status"] == "error"
    assert "is empty (0 bytes)" in report.loc[str(folder / "interrupted.csv"), "message"]
    assert report.loc[str(folder / "settings.csv"), "status"] == "ignored"


def test_exit_code_one_when_a_file_failed(sim_dir, tmp_path, capsys):
    broken = tmp_path / "broken.csv"
    broken.write_text('"frame","x [nm]","y [nm]"\n1,2,abc\n')
    argv = ["batch", *_inputs(sim_dir, 2), str(broken), "-o", str(tmp_path / "out"), "--method", "rcc", "--workers",
            "2", "--segment-frames", "100", "--verbose"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "error" in captured.err and "broken.csv" in captured.err and "'abc' is not a number" in captured.err
    assert captured.err.count("done ") == 2
    assert "3 inputs: 2 done, 1 error" in captured.out or "3 inputs: 1 error, 2 done" in captured.out
    report = pd.read_csv(tmp_path / "out" / "batch_report.csv")
    assert sorted(report["status"]) == ["done", "done", "error"]
    # the good files alone: exit 0, and now they are skipped
    assert main(["batch", *_inputs(sim_dir, 2), "-o", str(tmp_path / "out"), "--method", "rcc", "--segment-frames",
                 "100", "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_usage_errors_are_one_line(sim_dir, tmp_path, capsys, monkeypatch):
    out = str(tmp_path / "out")
    assert main(["batch", *_inputs(sim_dir, 1), "-o", out, "--segment-frames", "100"]) == 1
    assert "need --method NAME" in capsys.readouterr().err
    assert main(["batch", *_inputs(sim_dir, 1), "-o", out, "--method", "rcc", "--rmax", "3"]) == 1
    assert "--rmax is not an option of method 'rcc'" in capsys.readouterr().err
    # an output that would replace an input
    cell = tmp_path / "cell.csv"
    cell.write_bytes((sim_dir / "fov0_locs.csv").read_bytes())
    (tmp_path / "cell_undrift.csv").write_bytes(cell.read_bytes())
    assert main(["batch", str(cell), str(tmp_path / "cell_undrift.csv"), "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "refusing to run" in err and "Traceback" not in err
    # a cluster without the extra installed
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["batch", *_inputs(sim_dir, 1), "-o", out, "--scheduler", "tcp://127.0.0.1:8786"]) == 1
    assert 'pip install "napari-smlm-drift[distributed]"' in capsys.readouterr().err


#: Runs the command line with Python's own Ctrl-C handler: a process started from a shell's background job
#: (``cmd &`` without job control, as CI runners may start the tests) inherits SIGINT ignored, and Python then
#: keeps it ignored, so the interrupt the test sends would be lost (the batch then finished all 5 files, exit 0).
CTRL_C_HANDLED = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
                  "sys.argv[0] = 'smlm-drift'; runpy.run_module('smlm_drift.cli.main', run_name='__main__')")


def _start_batch(sim_dir, out):
    argv = [sys.executable, "-c", CTRL_C_HANDLED, "batch", *_inputs(sim_dir, N_INTERRUPT_FILES), "-o", str(out),
            "--method", "rcc", "--workers", "1", "--verbose"]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_first_done(proc, out):
    deadline = time.monotonic() + WAIT_SECONDS
    report = out / "batch_report.csv"
    while time.monotonic() < deadline and proc.poll() is None:
        if report.exists() and (pd.read_csv(report)["status"] == "done").any():
            return
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"the batch did not finish a file in {WAIT_SECONDS} s: {proc.communicate()}")


def _assert_outputs_complete(sim_dir, out, report):
    """Every corrected table under its final name is whole; done rows have every output; cancelled ones none."""
    for name in os.listdir(out):
        if name.endswith("_undrift.csv"):
            source = sim_dir / (name[: -len("_undrift.csv")] + ".csv")
            locs = read_localizations(out / name)  # a half-written file would not parse, or would be short
            assert len(locs) == len(read_localizations(source)), name
    for _, row in report.iterrows():
        prefix = row["output"][: -len(".csv")]
        outputs = [row["output"], prefix + "_drift.csv", prefix + "_report.json"]
        if row["status"] == "done":
            assert all(os.path.exists(p) for p in outputs), row
        elif row["status"] == "cancelled":
            assert not any(os.path.exists(p) for p in outputs), row


def test_ctrl_c_stops_cleanly_and_the_batch_resumes(slow_dir, tmp_path):
    sim_dir = slow_dir
    out = tmp_path / "out"
    proc = _start_batch(sim_dir, out)
    _wait_for_first_done(proc, out)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    stdout, stderr = proc.communicate(timeout=WAIT_SECONDS)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    report = pd.read_csv(out / "batch_report.csv")
    assert len(report) == N_INTERRUPT_FILES  # finished rows kept, the rest marked
    assert set(report["status"]) == {"done", "cancelled"}
    _assert_outputs_complete(sim_dir, out, report)
    assert not [n for n in os.listdir(out) if n.startswith(".")]  # the stopped worker removed its temporary files
    n_done = int((report["status"] == "done").sum())

    assert main(["batch", *_inputs(sim_dir, N_INTERRUPT_FILES), "-o", str(out), "--method", "rcc", "--quiet"]) == 0
    statuses = pd.read_csv(out / "batch_report.csv")["status"]
    assert (statuses == "skipped").sum() == n_done and (statuses == "done").sum() == N_INTERRUPT_FILES - n_done


def test_killed_batch_leaves_no_partial_output(slow_dir, tmp_path):
    sim_dir = slow_dir
    out = tmp_path / "out"
    proc = _start_batch(sim_dir, out)
    _wait_for_first_done(proc, out)
    time.sleep(0.3)  # somewhere inside the next file
    os.killpg(proc.pid, signal.SIGKILL)  # the batch and its workers, without any chance to clean up
    proc.communicate(timeout=WAIT_SECONDS)
    report = pd.read_csv(out / "batch_report.csv")  # still a whole CSV: rewritten atomically per row
    assert (report["status"] == "done").sum() >= 1 and set(report["status"]) == {"done"}
    _assert_outputs_complete(sim_dir, out, report)

    assert main(["batch", *_inputs(sim_dir, N_INTERRUPT_FILES), "-o", str(out), "--method", "rcc", "--quiet"]) == 0
    report = pd.read_csv(out / "batch_report.csv")
    assert set(report["status"]) <= {"done", "skipped"} and len(report) == N_INTERRUPT_FILES
    _assert_outputs_complete(sim_dir, out, report)


def test_missing_frames_reaches_every_file(sim_dir, tmp_path, capsys):
    """``--missing-frames`` is a read option of batch too: it was left out of the options passed to the
    readers, so a file without a frame column failed with advice to pass the very option given."""
    table = pd.read_csv(sim_dir / "fov0_locs.csv")
    no_frames = tmp_path / "no_frames.csv"
    table.drop(columns=["frame"]).to_csv(no_frames, index=False)
    out = tmp_path / "out"
    argv = ["batch", str(no_frames), "-o", str(out), "--method", "rcc", "--segment-frames", "5000",
            "--missing-frames", "row", "--workers", "1", "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    report = pd.read_csv(out / "batch_report.csv")
    assert list(report["status"]) == ["done"]
    corrected = read_localizations(out / "no_frames_undrift.csv")
    assert len(corrected) == len(table)


def _tab_table(sim_dir, path):
    """fov0 of `sim_dir` as a tab-separated table; returns its rows."""
    table = pd.read_csv(sim_dir / "fov0_locs.csv")[["frame", "x [nm]", "y [nm]"]]
    table.to_csv(path, sep="\t", index=False)
    return len(table)


TAB_COLUMNS = ["--format", "csv", "--columns", "frame=frame,x=x [nm],y=y [nm]"]


def test_tab_delimiter_as_typed(sim_dir, tmp_path, capsys):
    """``--delimiter '\\t'`` reads a tab-separated file (it failed with an internal error, exit 3, and no
    batch_report.csv); a delimiter that is not one character fails the file, recorded in the report."""
    folder = tmp_path / "in"
    folder.mkdir()
    n = _tab_table(sim_dir, folder / "a.tsv")
    out = tmp_path / "out"
    argv = ["batch", str(folder), "-o", str(out), *TAB_COLUMNS, "--method", "rcc", "--segment-frames", "100",
            "--workers", "1", "--quiet"]
    assert main([*argv, "--delimiter", "\\t"]) == 0, capsys.readouterr().err
    assert list(pd.read_csv(out / "batch_report.csv")["status"]) == ["done"]
    assert len(read_localizations(out / "a_undrift.csv")) == n
    bad_out = tmp_path / "bad_out"
    argv[3] = str(bad_out)
    assert main([*argv, "--delimiter", "ab"]) == 1
    report = pd.read_csv(bad_out / "batch_report.csv")
    assert list(report["status"]) == ["error"]
    assert "'ab': it must be one character" in report["message"][0]


def test_no_progress_bar_in_a_log_file(sim_dir, tmp_path, capsys):
    """stderr that is not a terminal (a log file, a pipe: capsys here) gets the status lines and no bar: the bar
    wrote 'batch: 0file [00:00, ?file/s]' and a redrawn line per file into logs, unlike estimate's progress."""
    argv = ["batch", *_inputs(sim_dir, 1), "-o", str(tmp_path / "out"), "--method", "rcc", "--segment-frames",
            "100", "--workers", "1", "--verbose"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "done " in err and "fov0_locs.csv" in err  # the status line of the file
    assert "batch:" not in err and "file/s" not in err, err
