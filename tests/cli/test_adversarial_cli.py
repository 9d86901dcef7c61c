"""The command line under hostile use (issue 20 items 1, 2, 8, 10, 12, 13; issue 14 item 6).

Every refusal is one line with exit code 1 and leaves every file as it was;
exit code 3 is kept for bugs.
"""

import io
import os
import re
import signal
import stat
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from smlm_drift import LocalizationFileError, read_localizations, write_localizations
from smlm_drift.cli import main as cli_main
from smlm_drift.cli._progress import ProgressBar
from smlm_drift.cli.main import main
from smlm_drift.io._atomic import TEMP_PREFIX
from smlm_drift.simulate import simulate


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    return simulate(n_frames=300, locs_per_frame=20, drift="smooth", drift_max_nm=60, rng=5)


@pytest.fixture
def files(sim, tmp_path):
    paths = sim.write(tmp_path / "s")
    write_localizations(sim.locs, tmp_path / "p_locs.hdf5", pixel_size_nm=100.0)
    os.symlink(paths["locs"], tmp_path / "link.csv")
    os.link(paths["locs"], tmp_path / "hard.csv")
    return {"in": paths["locs"], "drift": paths["drift"], "pic": str(tmp_path / "p_locs.hdf5"),
            "pic_yaml": str(tmp_path / "p_locs.yaml"), "link": str(tmp_path / "link.csv"),
            "hard": str(tmp_path / "hard.csv"), "out": str(tmp_path / "out.csv"), "dir": tmp_path}


def _snapshot(folder):
    return {name: (folder / name).read_bytes() for name in sorted(os.listdir(folder)) if (folder / name).is_file()}


def _one_line_error(capsys, rc, expected_rc=1):
    err = capsys.readouterr().err
    assert rc == expected_rc, err
    lines = [line for line in err.strip().splitlines() if not line.startswith("smlm-drift: warning:")]
    assert len(lines) == 1 and lines[0].startswith("smlm-drift: "), err
    return lines[0]


# ------------------------------------------------------------------ item 1: data loss
@pytest.mark.parametrize(
    "args, message",
    [
        (["estimate", "{in}", "-o", "{in}", "--method", "rcc"], r"'.*s_locs.csv' \(-o\): it is the input file"),
        (["estimate", "{in}", "-o", "{link}", "--method", "rcc"], r"link.csv' \(-o\): it is '.*s_locs.csv' \(the same "
                                                                  r"file by a link\), the input file"),
        (["estimate", "{in}", "-o", "{hard}", "--method", "rcc"], r"hard.csv' \(-o\): it is .* the input file"),
        (["correct", "{in}", "-o", "{out}", "--drift", "{drift}", "--save-drift", "{in}"], r"\(--save-drift\): it is "
                                                                                           r"the input file"),
        (["correct", "{in}", "-o", "{out}", "--drift", "{drift}", "--save-drift", "{out}"], r"-o '.*out.csv' and "
                                                                                            r"--save-drift .* are the same file"),
        (["correct", "{in}", "-o", "{out}", "--drift", "{drift}", "--save-drift", "{drift}"], r"the --drift file"),
        (["correct", "{pic}", "-o", "{out}", "--drift", "{drift}", "--save-drift", "{pic_yaml}"], r"p_locs.yaml' "
                                                                                                  r"\(--save-drift\): it is the input's YAML"),
        (["correct", "{in}", "-o", "{in}", "--drift", "{drift}", "--save-drift", "{in}", "--overwrite"],
         r"\(--save-drift\): it is the input file this command reads; write to a new file$"),
        (["convert", "{in}", "{link}"], r"link.csv' \(OUTPUT\): it is .* the input file this command reads; write to "
                                        r"a new file or pass --overwrite"),
    ],
)
def test_no_command_replaces_a_file_it_reads_or_writes(files, capsys, args, message):
    before = _snapshot(files["dir"])
    rc = main([a.format(**files) for a in args] + ["--quiet"])
    line = _one_line_error(capsys, rc)
    assert "refusing to overwrite" in line or "are the same file" in line
    import re

    assert re.search(message, line), line
    assert _snapshot(files["dir"]) == before  # nothing written, nothing replaced


def test_overwrite_lets_correct_replace_its_input_only_with_the_corrected_table(files, capsys):
    assert main(["correct", files["in"], "-o", files["in"], "--drift", files["drift"], "--overwrite", "--quiet"]) == 0
    assert len(read_localizations(files["in"])) > 0


def test_overwrite_does_not_let_save_drift_replace_a_table(files, capsys):
    """``correct --overwrite`` may replace the input with the corrected table, nothing else: it let --save-drift
    put a drift CSV over another localization table."""
    other = files["dir"] / "other_locs.csv"
    other.write_bytes(open(files["in"], "rb").read())
    before = _snapshot(files["dir"])
    rc = main(["correct", files["in"], "-o", files["in"], "--drift", files["drift"], "--save-drift", str(other),
               "--overwrite", "--quiet"])
    line = _one_line_error(capsys, rc)
    assert re.search(r"refusing to replace '.*other_locs\.csv' \(--save-drift\) with a drift CSV", line), line
    # the advice is one that works: --overwrite, already given, does not apply to --save-drift
    assert "new file name" in line and "--overwrite does not apply" in line, line
    assert _snapshot(files["dir"]) == before  # refused before any work: the input not replaced either


@pytest.mark.parametrize("command", ["correct", "convert"])
def test_a_picasso_output_does_not_replace_a_yaml_of_the_users_own(files, capsys, command):
    """A Picasso output writes NAME.yaml beside NAME.hdf5: a YAML of the user's own there was replaced without
    a word (QA finding); refused before any work, and written when --overwrite allows it."""
    own = files["dir"] / "analysis.yaml"
    own.write_text("my: important\nconfig: 1\n")
    args = [command, files["in"], str(files["dir"] / "analysis.hdf5"), "--pixel-size-nm", "100"]
    if command == "correct":
        args = ["correct", files["in"], "-o", str(files["dir"] / "analysis.hdf5"), "--drift", files["drift"],
                "--pixel-size-nm", "100"]
    before = _snapshot(files["dir"])
    line = _one_line_error(capsys, main([*args, "--quiet"]))
    assert "analysis.yaml" in line and "not Picasso metadata" in line and "'my: important'" in line, line
    assert _snapshot(files["dir"]) == before
    assert main([*args, "--quiet", "--overwrite"]) == 0
    assert len(read_localizations(files["dir"] / "analysis.hdf5")) == len(read_localizations(files["in"]))


def test_a_picasso_output_replaces_its_own_pair(files, capsys):
    """The YAML of an existing Picasso pair is Picasso metadata: writing the pair again needs no --overwrite."""
    target = files["dir"] / "again_locs.hdf5"
    args = ["convert", files["pic"], str(target), "--quiet"]
    assert main(args) == 0
    assert main(args) == 0
    assert len(read_localizations(target)) == len(read_localizations(files["pic"]))


# ------------------------------------------------------------------ item 2: devices and pipes
def test_binary_output_onto_a_pipe_is_refused_before_the_work(files, capsys, monkeypatch):
    fifo = files["dir"] / "pipe.hdf5"
    os.mkfifo(fifo)
    monkeypatch.setattr("smlm_drift.cli.estimate_commands.estimate_drift", _must_not_estimate)
    line = _one_line_error(capsys, main(["correct", files["in"], "-o", str(fifo), "--method", "rcc"]))
    assert "is not a regular file (a device or pipe) and this format needs one" in line
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_drift_to_a_pipe_is_streamed_not_renamed_over(files):
    fifo = files["dir"] / "pipe.csv"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(open(fifo).read()))  # noqa: SIM115
    reader.start()
    assert main(["estimate", files["in"], "-o", str(fifo), "--method", "rcc", "--quiet"]) == 0
    reader.join(timeout=60)
    assert received[0].splitlines()[:2] == ["# smlm-drift drift; frame_origin=1", "frame,x_nm,y_nm"]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


# ------------------------------------------------------------------ item 10: outputs checked before the work
def _must_not_estimate(*args, **kwargs):
    raise AssertionError("the estimate ran before the output paths were checked")


@pytest.mark.parametrize("command", ["estimate", "correct"])
def test_missing_output_folder_is_reported_before_estimating(files, capsys, monkeypatch, command):
    monkeypatch.setattr("smlm_drift.cli.estimate_commands.estimate_drift", _must_not_estimate)
    # issue: reported only after a full estimate (22 s)
    rc = main([command, files["in"], "-o", str(files["dir"] / "no/such/folder/x.csv"), "--method", "rcc"])
    line = _one_line_error(capsys, rc)
    assert "cannot write" in line and "folder" in line and "does not exist" in line


def test_failing_save_drift_fails_before_the_corrected_table_is_written(files, capsys, monkeypatch):
    monkeypatch.setattr("smlm_drift.cli.estimate_commands.estimate_drift", _must_not_estimate)
    rc = main(["correct", files["in"], "-o", files["out"], "--method", "rcc", "--save-drift",
               str(files["dir"] / "missing" / "d.csv")])
    assert "does not exist" in _one_line_error(capsys, rc)
    assert not os.path.exists(files["out"])  # issue: the corrected table was written before --save-drift failed


def test_drift_target_holding_something_else_is_refused_before_estimating(files, capsys, monkeypatch):
    monkeypatch.setattr("smlm_drift.cli.estimate_commands.estimate_drift", _must_not_estimate)
    sites = str(files["dir"] / "s_sites.csv")
    line = _one_line_error(capsys, main(["estimate", files["in"], "-o", sites, "--method", "rcc"]))
    assert "refusing to replace" in line and "with a drift CSV" in line and "--overwrite" in line


# ------------------------------------------------------------------ item 8: a drift file not matching the data
def _half_drift(files):
    lines = open(files["drift"]).read().splitlines()
    half = files["dir"] / "half_drift.csv"
    half.write_text("\n".join(lines[: 2 + 150]) + "\n")  # comment, header, frames 1..150 of 1..300
    return str(half)


def test_partial_drift_file_is_refused_unless_extrapolation_is_asked(files, capsys):
    half = _half_drift(files)
    line = _one_line_error(capsys, main(["correct", files["in"], "-o", files["out"], "--drift", half]))
    assert "the drift covers frames 1..150 of the localizations' frames 1..300" in line
    assert "--extrapolate hold|linear" in line and not os.path.exists(files["out"])
    assert main(["correct", files["in"], "-o", files["out"], "--drift", half, "--extrapolate", "hold", "--quiet"]) == 0
    assert "extrapolated there (hold)" in capsys.readouterr().err


# ------------------------------------------------------------------ item 12: signals, Ctrl-C, progress
SLOW_WRITER = """
import sys, time, pathlib
import pandas as pd
from smlm_drift.cli.main import main
real = pd.DataFrame.to_csv
def slow(self, *args, **kwargs):
    real(self, *args, **kwargs)
    pathlib.Path(sys.argv[3]).write_text("writing")
    time.sleep(60)
pd.DataFrame.to_csv = slow
import smlm_drift.io.thunderstorm as thunderstorm
thunderstorm.append_numeric_rows = lambda df, fh: False  # the pandas path, slowed down above
sys.exit(main(["convert", sys.argv[1], sys.argv[2], "--quiet"]))
"""


def test_sigterm_removes_the_temporary_and_leaves_no_target(files, tmp_path):
    target, marker = files["dir"] / "converted.csv", tmp_path / "marker"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, files["in"], str(target), str(marker)],
                            stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(600):
            if marker.exists() or proc.poll() is not None:
                break
            time.sleep(0.1)
        assert marker.exists(), proc.stderr.read() if proc.poll() is not None else "writer did not start"
        assert [n for n in os.listdir(files["dir"]) if n.startswith(TEMP_PREFIX)]  # the write is under way
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143 and "smlm-drift: terminated" in err
    assert not target.exists()
    assert [n for n in os.listdir(files["dir"]) if n.startswith(TEMP_PREFIX)] == []  # issue: hidden leftovers


def test_ctrl_c_while_loading_the_commands_is_one_line(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_main.importlib, "import_module", interrupted)
    assert main(["info", "x.csv"]) == 130
    assert capsys.readouterr().err == "smlm-drift: interrupted\n"


def test_the_entry_point_loads_no_numerical_stack_before_main():
    # Ctrl-C during `import numpy, pandas, numba` printed a traceback: they now load inside main()
    code = "import sys, smlm_drift.cli.main; print(sorted({m.split('.')[0] for m in sys.modules} & " \
           "{'numpy', 'pandas', 'numba', 'scipy', 'h5py'}))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_the_parser_and_the_help_load_no_pandas_scipy_or_estimator():
    # building the parser imported pandas (with the readers, 0.2-0.3 s) and the estimators (to list their
    # options, 0.3 s) on every start-up; they now load when a command runs, and only what it runs
    code = ("import sys, contextlib, io; from smlm_drift.cli.main import build_parser, main\n"
            "build_parser().parse_known_args(['estimate', 'x.csv', '-o', 'd.csv', '--method', 'rcc'])\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
            "    main(['--help'])\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'pandas', 'scipy', 'numba', 'h5py', 'yaml', "
            "'pyarrow'}), sorted(m for m in sys.modules if m.startswith(('smlm_drift.estimators.xcorr', "
            "'smlm_drift.estimators.smss', 'smlm_drift.estimators.plss', 'smlm_drift.estimators.auto', "
            "'smlm_drift.io._common', 'smlm_drift.io.thunderstorm', 'smlm_drift.io.picasso', "
            "'smlm_drift.io.text_tables'))))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[] []", proc.stderr


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_draws_nothing_into_a_log_file():
    log = io.StringIO()  # not a terminal: issue saw '\r' bars in log files
    bar = ProgressBar("rcc", stream=log, show_after_seconds=0)
    for done in range(11):
        bar(done, 10)
    bar.close()
    assert log.getvalue() == ""
    terminal = _Terminal()
    bar = ProgressBar("rcc", stream=terminal, show_after_seconds=0)
    for done in range(11):
        bar(done, 10)
    bar.close()
    assert "\rrcc:" in terminal.getvalue()  # the same bar on a terminal


# ------------------------------------------------------------------ issue 14 item 6: user errors and bugs
@pytest.mark.parametrize("error", [KeyError("x"), TypeError("bad operand"), IndexError("index 3"), AttributeError("a")])
def test_bugs_exit_3_with_the_debug_hint(files, capsys, monkeypatch, error):
    def broken(locs):
        raise error

    monkeypatch.setattr("smlm_drift.cli.io_commands.describe", broken)
    line = _one_line_error(capsys, main(["info", files["in"]]), expected_rc=3)
    assert f"internal error, a bug in smlm-drift ({type(error).__name__}" in line and "SMLM_DRIFT_DEBUG=1" in line
    monkeypatch.setenv("SMLM_DRIFT_DEBUG", "1")
    with pytest.raises(type(error)):
        main(["info", files["in"]])


@pytest.mark.parametrize("error", [LocalizationFileError("'f.csv': broken; fix it"), ValueError("rmax_nm must be > 0"),
                                   PermissionError("permission denied: 'out.csv'"), MemoryError()])
def test_user_errors_exit_1(files, capsys, monkeypatch, error):
    def failing(locs):
        raise error

    monkeypatch.setattr("smlm_drift.cli.io_commands.describe", failing)
    line = _one_line_error(capsys, main(["info", files["in"]]))
    assert line.startswith("smlm-drift: error: ")


# ------------------------------------------------------------------ item 13: advice that can be followed
def test_missing_frames_flag_exists_where_the_advice_is_given(tmp_path, capsys):
    rng = np.random.default_rng(0)
    path = tmp_path / "noframe.csv"
    # 20 sites localized 10 times each, in random order (a structureless field is refused: issue 18)
    sites = rng.uniform(0, 5000, (20, 2))
    xy = sites[rng.integers(0, 20, 200)] + rng.normal(0, 5.0, (200, 2))
    path.write_text('"x [nm]","y [nm]"\n' + "".join(f"{a},{b}\n" for a, b in xy))
    line = _one_line_error(capsys, main(["estimate", str(path), "-o", str(tmp_path / "d.csv"), "--method", "rcc"]))
    assert "--missing-frames row" in line
    rc = main(["estimate", str(path), "-o", str(tmp_path / "d.csv"), "--method", "rcc", "--missing-frames", "row",
               "--quiet", "--segment-frames", "50"])
    assert rc == 0, capsys.readouterr().err


def test_dev_stdout_on_a_pipe_or_a_redirected_file_gets_the_output(files, tmp_path):
    """``-o /dev/stdout`` (documented as written in place) failed on a pipe with "[Errno 2] No such file or
    directory: '/proc/PID/fd/.smlm-drift-...'" (its resolved name, pipe:[N], is no file), and an estimate
    redirected to a new file refused the empty file as 'holding something else'."""
    import smlm_drift

    env = {**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(smlm_drift.__file__))}
    command = [sys.executable, "-m", "smlm_drift.cli"]
    corrected = subprocess.run([*command, "correct", files["in"], "-o", "/dev/stdout", "--drift", files["drift"],
                                "--quiet"], capture_output=True, text=True, env=env, timeout=300)
    assert corrected.returncode == 0, corrected.stderr
    lines = corrected.stdout.splitlines()
    assert lines[0].startswith('"frame","x [nm]","y [nm]"')
    assert len(lines) == len(read_localizations(files["in"])) + 1
    redirected = tmp_path / "drift_from_stdout.csv"
    with open(redirected, "w") as fh:
        estimated = subprocess.run([*command, "estimate", files["in"], "-o", "/dev/stdout", "--method", "rcc",
                                    "--quiet"], stdout=fh, stderr=subprocess.PIPE, text=True, env=env, timeout=300)
    assert estimated.returncode == 0, estimated.stderr
    assert redirected.read_text().splitlines()[:2] == ["# smlm-drift drift; frame_origin=1", "frame,x_nm,y_nm"]
