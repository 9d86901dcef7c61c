"""Which files a batch corrects, and where each one's outputs go.

Inputs are files, folders (searched recursively for localization files) or glob
patterns.  Every output lands flat in one output folder under the input's stem;
inputs whose stems collide get the folders that tell them apart in their names,
and inputs of one folder that differ only in their extension get it too.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "DiscoveredInputs",
    "OutputPlan",
    "LOCALIZATION_EXTENSIONS",
    "OUTPUT_SUFFIX",
    "REPORT_NAME",
    "discover_inputs",
    "plan_outputs",
    "check_no_input_replaced",
    "make_output_folder",
]

#: Extensions a folder is searched for (the readers' formats, see ``smlm_drift.READ_FORMATS``).
LOCALIZATION_EXTENSIONS = (".csv", ".tsv", ".txt", ".hdf5", ".h5", ".mat", ".smlm")
#: Text extensions: in a folder, such a file is an input only when its header is a known layout.
_TEXT_EXTENSIONS = (".csv", ".tsv", ".txt")
#: Appended to the stem of every corrected file (Picasso's own undrift output uses it too).
OUTPUT_SUFFIX = "_undrift"
#: The batch report in the output folder.
REPORT_NAME = "batch_report.csv"
#: Output extensions kept as they are; every other input is written as ThunderSTORM CSV.
_KEPT_EXTENSIONS = (".csv", ".hdf5", ".h5")


@dataclass(frozen=True)
class DiscoveredInputs:
    """Result of :func:`discover_inputs`.

    Attributes
    ----------
    paths : tuple of str
        Absolute paths of the files to correct, in the order given (folders sorted), without duplicates.
    ignored : tuple of (str, str)
        Files found in folders that are not localization tables, with the reason.
    """

    paths: tuple[str, ...]
    ignored: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class OutputPlan:
    """Where the outputs of one input go (absolute paths).

    Attributes
    ----------
    input : str
        The input file.
    locs : str
        Corrected localizations, ``<name>_undrift.<ext>``.
    drift_csv : str
        The drift used, ``<name>_undrift_drift.csv``.
    report_json : str
        The per-file report, ``<name>_undrift_report.json``; written last, so it marks a complete output.
    sidecars : tuple of str
        Further files the writer produces with `locs` (Picasso's YAML).
    """

    input: str
    locs: str
    drift_csv: str
    report_json: str
    sidecars: tuple[str, ...] = ()

    @property
    def outputs(self) -> tuple[str, ...]:
        """Every file written for this input, the report JSON last."""
        return (self.locs, *self.sidecars, self.drift_csv, self.report_json)


def _has_glob(text: str) -> bool:
    return any(ch in text for ch in "*?[")


def _is_own_output(name: str) -> bool:
    stem = os.path.splitext(name)[0]
    return name == REPORT_NAME or stem.endswith(OUTPUT_SUFFIX) or OUTPUT_SUFFIX + "_" in stem


def _generic_header_lacks(path: str, read_options: Mapping[str, Any]) -> str | None:
    """For a generic table (``format="csv"``): None when the header names every column of the mapping (or no
    mapping is given: the reader then says what it needs), else the reason."""
    from smlm_drift.io._common import guess_delimiter, normalize_delimiter, read_first_line, split_header

    columns = read_options.get("columns") or {}
    try:
        delimiter = normalize_delimiter(read_options.get("delimiter"))
    except ValueError:  # not a delimiter: the reader refuses it for this file, recorded as its failure
        return None
    first = read_first_line(path)
    delimiter = delimiter or guess_delimiter(first)
    missing = sorted(set(columns.values()) - set(split_header(first, delimiter)))
    return f"{path!r}: the header lacks the columns {missing} named by columns= (--columns)" if missing else None


def _recognised(path: str, read_options: Mapping[str, Any]) -> str | None:
    """None when `path` is a localization table of a known layout (or, read as a generic table, has the columns
    the read options name), else the reason it is not."""
    from smlm_drift.io import detect_format

    try:
        if read_options.get("format") == "csv":
            ext = os.path.splitext(path)[1].lower()
            if ext not in _TEXT_EXTENSIONS:
                return f"{path!r} is a {ext} file, and format='csv' (--format csv) reads text tables"
            return _generic_header_lacks(path, read_options)
        detect_format(path)
    except (ValueError, OSError) as exc:
        return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return None


def _is_empty(path: str) -> bool:
    """True for a file of 0 bytes (False when it cannot be looked at: the reader then says why)."""
    try:
        return os.path.getsize(path) == 0
    except OSError:
        return False


def _scan_folder(folder: str, skip: str | None, read_options: Mapping[str, Any]
                 ) -> tuple[list[str], list[tuple[str, str]]]:
    found: list[str] = []
    ignored: list[tuple[str, str]] = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and os.path.join(root, d) != skip)
        for name in sorted(files):
            ext = os.path.splitext(name)[1].lower()
            if name.startswith(".") or ext not in LOCALIZATION_EXTENSIONS or _is_own_output(name):
                continue
            path = os.path.join(root, name)
            text = ext in _TEXT_EXTENSIONS or read_options.get("format") == "csv"
            # an empty text table is a damaged input (an interrupted save), not another kind of file: taken, so
            # that it fails when read, with the reader's reason, as an empty .hdf5 does
            empty = ext in _TEXT_EXTENSIONS and _is_empty(path)
            reason = _recognised(path, read_options) if text and not empty else None
            if reason is None:
                found.append(path)
            else:
                ignored.append((path, f"not a localization table ({reason.split('; ')[0]}); name the file itself, "
                                      "with the read options it needs, to read it"))
    return found, ignored


def discover_inputs(inputs: str | os.PathLike | Iterable[str | os.PathLike], *,
                    out_dir: str | os.PathLike | None = None, read_options: Mapping[str, Any] | None = None
                    ) -> DiscoveredInputs:
    """Expand files, folders and glob patterns into the list of files to correct.

    Parameters
    ----------
    inputs : path-like or iterable of path-like
        Files (taken as they are, whatever their content), folders (searched recursively for
        files with an extension in ``LOCALIZATION_EXTENSIONS``; text files only when their header
        is a known layout or they are empty (0 bytes: they fail when read, with the reason), the
        batch's own outputs never) and glob patterns (``**`` recurses; the batch's own outputs are
        left out).
    out_dir : path-like, optional
        The output folder, never searched.
    read_options : mapping, optional
        How the files will be read (keywords of :func:`smlm_drift.read_localizations`): with
        ``format="csv"`` a text file in a folder is an input when its header names the columns of
        ``columns`` (no known layout needed).

    Raises
    ------
    FileNotFoundError
        An input that is neither a file, a folder nor a pattern matching something; folders alone
        that hold no localization file.
    ValueError
        No input at all.
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    skip = os.path.abspath(out_dir) if out_dir is not None else None
    paths: list[str] = []
    ignored: list[tuple[str, str]] = []
    folders: list[str] = []
    for item in inputs:
        text = os.fspath(item)
        if os.path.isdir(text):
            found, skipped = _scan_folder(os.path.abspath(text), skip, read_options or {})
            paths += found
            ignored += skipped
            folders.append(text)
        elif os.path.isfile(text):
            paths.append(os.path.abspath(text))
        elif _has_glob(text):
            matches = sorted(glob.glob(text, recursive=True))
            files = [m for m in matches if os.path.isfile(m) and not _is_own_output(os.path.basename(m))]
            if not files:
                raise FileNotFoundError(f"input pattern {text!r} matches no file")
            paths += [os.path.abspath(m) for m in files]
        else:
            raise FileNotFoundError(f"input {text!r} is not a file, a folder or a pattern matching a file")
    if not paths and not ignored and folders:
        raise FileNotFoundError(
            f"no localization file in {', '.join(map(repr, folders))} (searched recursively for "
            f"{', '.join(LOCALIZATION_EXTENSIONS)}; hidden files and a batch's own outputs left out); check the "
            "folder, or name the files or a glob pattern"
        )
    if not paths and not ignored:
        raise ValueError("no input given: name localization files, folders or glob patterns")
    seen: set[str] = set()
    unique = []
    for p in paths:
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return DiscoveredInputs(paths=tuple(unique), ignored=tuple(ignored))


def _output_extension(path: str) -> str:
    """The corrected file's extension: the input's for ThunderSTORM CSV and Picasso HDF5, else ``.csv``.  An
    ``.h5``/``.hdf5`` of another format (DECODE, SMAP) has no writer: it was written as a Picasso file that kept
    DECODE's name."""
    ext = os.path.splitext(path)[1].lower()
    if ext in (".hdf5", ".h5") and os.path.isfile(path):
        from smlm_drift.io import detect_format

        try:
            if detect_format(path) != "picasso":
                return ".csv"
        except (ValueError, OSError):  # unreadable: fails when it is read, with its reason
            pass
    return ext if ext in _KEPT_EXTENSIONS else ".csv"


def _distinct_names(paths: Sequence[str]) -> list[str]:
    """Base names for the outputs, no two alike (case ignored): the stem, unless another input has the same
    stem; then the folders below the colliding inputs' common folder, joined by ``__``, before the stem, and
    for inputs of one folder that differ only in their extension, that extension after it (``cell_csv``,
    ``cell_hdf5``); a number last for what still collides (stems differing only in case).

    The stem alone decides, not the corrected file's name: ``cell.csv`` and ``cell.hdf5`` give corrected
    files of different extensions but would share ``cell_undrift_drift.csv`` and ``cell_undrift_report.json``.
    The names depend on the set of inputs and their order only, never on which worker finishes first.
    """
    names = [os.path.splitext(os.path.basename(p))[0] for p in paths]
    for members in _collisions(names):
        common = os.path.commonpath([os.path.dirname(paths[i]) for i in members])
        for i in members:
            rel = os.path.relpath(os.path.dirname(paths[i]), common)
            parts = [] if rel == "." else rel.split(os.sep)
            names[i] = "__".join([*parts, names[i]])
    for members in _collisions(names):
        for i in members:
            names[i] = f"{names[i]}_{os.path.splitext(paths[i])[1].lstrip('.').lower() or 'noext'}"
    while collisions := _collisions(names):  # stems differing only in case, or a suffix met another stem
        for members in collisions:
            for n, i in enumerate(members):
                names[i] = f"{names[i]}_{n + 1}"
    return names


def _collisions(names: list[str]) -> list[list[int]]:
    """Indices of the names that are alike once case is ignored, one list per name."""
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        groups.setdefault(name.casefold(), []).append(i)
    return [m for m in groups.values() if len(m) > 1]


def plan_outputs(paths: Sequence[str], out_dir: str | os.PathLike) -> list[OutputPlan]:
    """Output paths of every input in `out_dir` (see :class:`OutputPlan`), no two alike.

    ``cell.csv`` → ``cell_undrift.csv``; Picasso ``.hdf5``/``.h5`` stay Picasso HDF5 (with their YAML);
    every other format (DECODE's ``.h5`` too) is written as ThunderSTORM CSV.  Inputs ``a/cell.csv`` and ``b/cell.csv``
    become ``a__cell_undrift.csv`` and ``b__cell_undrift.csv``; ``cell.csv`` and ``cell.hdf5`` of one folder become
    ``cell_csv_undrift.csv`` and ``cell_hdf5_undrift.hdf5`` (each with its own ``_drift.csv`` and ``_report.json``).
    A stem no other input shares keeps its plain name.
    """
    out_dir = os.path.abspath(os.fspath(out_dir))
    plans = []
    for path, name in zip(paths, _distinct_names(list(paths))):
        ext = _output_extension(path)
        base = os.path.join(out_dir, name + OUTPUT_SUFFIX)
        sidecars = (base + ".yaml",) if ext in (".hdf5", ".h5") else ()
        plans.append(
            OutputPlan(
                input=path,
                locs=base + ext,
                drift_csv=base + "_drift.csv",
                report_json=base + "_report.json",
                sidecars=sidecars,
            )
        )
    return plans


def check_no_input_replaced(plans: Sequence[OutputPlan], out_dir: str | os.PathLike) -> None:
    """Refuse a batch in which an output (or the report) would replace an input or its YAML.

    Raises
    ------
    smlm_drift.io.OverwriteError
        Naming the input and the output.
    """
    from smlm_drift.io import OverwriteError

    protected: dict[str, str] = {}
    for plan in plans:
        protected[os.path.realpath(plan.input)] = plan.input
        if os.path.splitext(plan.input)[1].lower() in (".hdf5", ".h5"):
            yaml = os.path.splitext(plan.input)[0] + ".yaml"
            protected[os.path.realpath(yaml)] = yaml
    targets = [(p.input, out) for p in plans for out in p.outputs]
    targets.append(("the batch", os.path.join(os.fspath(out_dir), REPORT_NAME)))
    for owner, out in targets:
        hit = protected.get(os.path.realpath(out))
        if hit is not None:
            raise OverwriteError(
                f"refusing to run: the output {out!r} (of {owner!r}) would replace the input {hit!r}; "
                "choose another output folder (-o) or rename the input"
            )


def make_output_folder(out_dir: str) -> None:
    """Create the output folder (and its parents) before any work; refuse, naming it, a path that is a file,
    cannot be made or cannot be written.

    Raises
    ------
    smlm_drift.errors.OutputPathError
        With the folder, the option (``out_dir``, ``-o``) and the fix.
    """
    from smlm_drift.errors import OutputPathError

    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise OutputPathError(f"output folder {out_dir!r} (out_dir, -o) is a file, not a folder; give the path of a "
                              "folder (it is created when missing)")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"cannot create the output folder {out_dir!r} (out_dir, -o): {exc.strerror or exc}; "
                              "give a folder that can be created or written") from None
    if not os.access(out_dir, os.W_OK):
        raise OutputPathError(f"output folder {out_dir!r} (out_dir, -o) is not writable; give a folder you may "
                              "write to")
