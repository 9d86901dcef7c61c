"""``smlm-drift info`` / ``convert``: right counts, one-line errors, exit codes."""

import subprocess
import sys

import pytest

from smlm_drift import read_localizations
from smlm_drift.cli.main import main


def test_info_reports_counts(shared_data, capsys):
    assert main(["info", str(shared_data / "picasso-testdata/testdata_locs.hdf5")]) == 0
    out = capsys.readouterr().out
    assert "localizations: 564" in out
    assert "frames:        11..990" in out
    assert "pixel size:    130 nm" in out
    assert "per frame:     0.576 localizations on average" in out  # 564 over frames 11..990


def test_info_gives_a_sparse_files_localizations_per_frame_in_significant_digits(tmp_path, capsys):
    path = tmp_path / "sparse.csv"
    path.write_text("frame,x [nm],y [nm]\n" + "".join(f"{f},{f % 7}.5,{f % 5}.5\n" for f in range(1, 4378, 313)))
    assert main(["info", str(path)]) == 0
    assert "per frame:     0.00344 localizations on average" in capsys.readouterr().out  # 14 over 1..4070: was "0.00"


def test_info_3d_file(shared_data, capsys):
    assert main(["info", str(shared_data / "thunderstorm-3d-leterrier/ThunderSTORM_TS3D.csv")]) == 0
    out = capsys.readouterr().out
    assert "localizations: 11,195" in out and "z (nm):" in out


def test_info_file_without_frames(shared_data, capsys):
    assert main(["info", str(shared_data / "beads-cage-drift-tang2024/5.csv")]) == 0
    assert "localizations: 59" in capsys.readouterr().out


def test_convert(shared_data, tmp_path, capsys):
    out = tmp_path / "o_locs.hdf5"
    assert main(["convert", str(shared_data / "locan-format-examples/smap_dstorm_data.mat"), str(out)]) == 0
    assert len(read_localizations(out)) == 4884


@pytest.mark.parametrize(
    "args, message",
    [
        (["info", "/no/such/file.csv"], "does not exist"),
        (["info", "/"], "is a folder"),
        (["info", "--pixel-size-nm", "-5", "/no/such/file.csv"], "does not exist"),
    ],
)
def test_errors_are_one_line_without_traceback(args, message, capsys):
    assert main(args) == 1
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bad_file_via_subprocess(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text('"frame","x [nm]","y [nm]"\n1,2,oops\n')
    proc = subprocess.run([sys.executable, "-m", "smlm_drift.cli.main", "info", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "line 2, column 'y [nm]': 'oops' is not a number" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_convert_refuses_overwrite(shared_data, tmp_path, capsys):
    src = tmp_path / "b.csv"
    src.write_bytes((shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv").read_bytes())
    assert main(["convert", str(src), str(src)]) == 1
    assert "refusing to overwrite" in capsys.readouterr().err


def test_generic_columns_option(tmp_path, capsys):
    path = tmp_path / "g.csv"
    path.write_text("t,a,b\n3,2,3\n4,5,6\n")
    assert main(["info", str(path), "--format", "csv", "--columns", "frame=t,x=a,y=b", "--units", "um"]) == 0
    assert "localizations: 2" in capsys.readouterr().out
    assert main(["info", str(path), "--format", "csv", "--columns", "frame"]) == 1
    assert "is not role=column" in capsys.readouterr().err


def test_python_dash_m_runs_the_command(tmp_path):
    """``python -m smlm_drift.cli`` is the command (before: "'smlm_drift.cli' is a package and cannot be directly
    executed"), with its one-line errors."""
    proc = subprocess.run([sys.executable, "-m", "smlm_drift.cli", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("usage: smlm-drift")
    proc = subprocess.run([sys.executable, "-m", "smlm_drift.cli", "info", str(tmp_path / "none.csv")],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stderr.strip() == f"smlm-drift: error: localization file {str(tmp_path / 'none.csv')!r} does not exist"


@pytest.mark.parametrize("command", ["info", "estimate"])
@pytest.mark.parametrize(
    "options, named",
    [
        (["--columns", "frame=frame,x=xx,y=y [nm]"], "--columns"),
        (["--units", "um"], "--units"),
        (["--columns", "frame=frame,x=x,y=y", "--delimiter", ";"], "--columns and --delimiter"),
    ],
)
def test_generic_csv_options_on_another_format_are_refused(shared_data, tmp_path, capsys, command, options, named):
    """Before: ignored (the ThunderSTORM reader took its own columns), so the drift was of other columns than
    asked for, without a word."""
    path = str(shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv")
    output = ["-o", str(tmp_path / "d.csv")] if command == "estimate" else []
    assert main([command, path, *output, *options]) == 1
    err = capsys.readouterr().err
    assert f"({named}): only read for a generic table (format='csv', --format csv), but {path!r} is read as " \
           "thunderstorm" in err
    assert "pass format='csv' (--format csv)" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d.csv").exists()


def test_generic_csv_options_with_format_csv_are_read(shared_data, capsys):
    path = str(shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv")
    assert main(["info", path, "--format", "csv", "--columns", "frame=frame,x=x [nm],y=y [nm]", "--units", "um"]) == 0
    assert "format:        csv" in capsys.readouterr().out


def test_a_table_of_unknown_columns_is_told_the_command_line_options(tmp_path, capsys):
    """The reader's advice names the command line's options, not only the Python API's ``columns={...}``."""
    path = tmp_path / "unknown.csv"
    path.write_text("t,a,b\n3,2,3\n")
    for args in ([], ["--format", "csv"]):  # detected, and read as generic CSV without --columns
        assert main(["info", str(path), *args]) == 1
        err = capsys.readouterr().err
        assert "--format csv --columns frame=..,x=..,y=.." in err and "unknown.csv" in err, args


def test_a_reader_that_stops_reading_is_no_error(shared_data):
    """``smlm-drift info FILE | head``: the pipe closed before the output was written ends the command quietly
    (before: "smlm-drift: error: [Errno 32] Broken pipe")."""
    path = shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv"
    proc = subprocess.Popen([sys.executable, "-m", "smlm_drift.cli", "info", str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # long before the child has imported and read the file
    err = proc.stderr.read()
    assert proc.wait() == 1
    assert err == ""


def test_tab_delimiter_as_typed_and_a_bad_one(tmp_path, capsys):
    """``--delimiter '\\t'`` (how most users type a tab): was an internal error, exit 3; a delimiter of more
    than one character is a one-line user error, exit 1."""
    path = tmp_path / "f.tsv"
    path.write_text("frame\tx [nm]\ty [nm]\n" + "".join(f"{i // 3}\t{1000 + i % 13}.5\t{2000 + i % 7}\n"
                                                       for i in range(300)))
    columns = ["--format", "csv", "--columns", "frame=frame,x=x [nm],y=y [nm]"]
    assert main(["info", str(path), *columns, "--delimiter", "\\t"]) == 0
    assert "localizations: 300" in capsys.readouterr().out
    assert main(["info", str(path), *columns, "--delimiter", "tab"]) == 0
    capsys.readouterr()
    assert main(["info", str(path), *columns, "--delimiter", "\\t\\t"]) == 1
    err = capsys.readouterr().err
    assert "it must be one character" in err and "for a tab '\\t'" in err and len(err.strip().splitlines()) == 1


def test_info_of_a_truncated_file_gives_the_median_of_the_precisions_read(tmp_path, capsys):
    """A file cut short (``head -c 5000``): its last line lacks the precision; ``info`` said "median nan nm"."""
    from smlm_drift import write_localizations
    from smlm_drift.simulate import simulate_preset

    full = tmp_path / "x.csv"
    write_localizations(simulate_preset("thesis", rng=1).locs, full)
    cut = tmp_path / "truncated.csv"
    cut.write_bytes(full.read_bytes()[:5000])
    n = len(read_localizations(full))
    assert main(["info", str(cut)]) == 0
    captured = capsys.readouterr()
    assert "nan" not in captured.out
    assert "uncertainty:   median 10.00 nm (from uncertainty [nm]; 1 of 119 missing or not finite, left out)" in captured.out
    assert "line 120 has 3 of 4 fields: the file may be truncated" in captured.err
    assert n > 119


def test_a_generic_table_written_as_thunderstorm_says_what_changed(tmp_path, capsys):
    """A generic CSV came out with other column names, nm and frames from 1 without a word (QA finding)."""
    src = tmp_path / "generic.csv"
    src.write_text("t,xpos,ypos,photons\n" + "".join(f"{f},{1.5 + f / 1e3},{2.5},{1000}\n" for f in range(50)))
    assert main(["convert", str(src), str(tmp_path / "out.csv"), "--format", "csv", "--columns",
                 "frame=t,x=xpos,y=ypos", "--units", "um", "--frame-origin", "0"]) == 0
    out = capsys.readouterr().out
    assert "columns renamed 't' -> 'frame', 'xpos' -> 'x [nm]', 'ypos' -> 'y [nm]'" in out, out
    assert "positions converted to nm" in out and "frames numbered from 1 (the input counts from 0)" in out, out
    written = (tmp_path / "out.csv").read_text().splitlines()
    assert written[0] == '"frame","x [nm]","y [nm]","photons"' and written[1].startswith("1,1500")
    assert main(["convert", str(tmp_path / "out.csv"), str(tmp_path / "again.csv")]) == 0
    assert "written as ThunderSTORM CSV" not in capsys.readouterr().out  # a ThunderSTORM input keeps its layout
