"""npe2 reader: a localization file opens as a render (Image) and, when not huge, a Points layer; the viewer
it opens into shows every z of a 3D table in its 2D view, as the widgets make it do (napari shows the Points
of a thin z slice only).

A file with rows that cannot be localizations (a blank or NaN position) is refused with the fix in the viewer's
words: the Drift correction dock's *Open file…* reads it through :func:`read_layers` too, and offers to drop
them (:func:`drop_invalid_question`).
"""

from __future__ import annotations

import os
from collections.abc import Callable

from smlm_drift._napari.datasets import project_added_tables
from smlm_drift._napari.layers import TABLE_KEY, LayerDataTuple, table_layer_data
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift.drift import read_drift_csv
from smlm_drift.errors import InvalidRowsError, MissingFramesError
from smlm_drift.io import LocalizationFileError, detect_format, read_localizations

__all__ = ["get_reader", "read_files", "read_layers", "invalid_rows_message", "drop_invalid_question",
           "OPEN_FILE_BUTTON", "needs_pixel_size", "missing_frames_message", "missing_frames_question"]

#: Extensions only localization files have here: a broken file of these is reported, not refused.
BROKEN_IS_OURS = (".hdf5", ".h5", ".smlm", ".mat")
#: Text extensions: an empty file of these is reported (it cannot be anyone's table).
TEXT_EXTENSIONS = (".csv", ".txt", ".tsv", ".dat")
#: The Drift correction dock's button that opens a file and offers to drop its invalid rows.
OPEN_FILE_BUTTON = "Open file…"


def get_reader(path: str | list[str]) -> Callable[[str | list[str]], list[LayerDataTuple]] | None:
    """Return a reader when `path` is a localization file this plugin understands."""
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    for p in paths:
        if not os.path.isfile(p):
            return None
        try:
            detect_format(p)
        except LocalizationFileError:
            # a file of the right extension that is broken, or empty: still ours, so the user gets our error
            # (a CSV that is not a localization table is left to other readers: it may be theirs)
            ext = os.path.splitext(p)[1].lower()
            if ext not in BROKEN_IS_OURS and not (ext in TEXT_EXTENSIONS and os.path.getsize(p) == 0):
                return None
        except OSError:
            return None
    return read_files


def read_files(path: str | list[str]) -> list[LayerDataTuple]:
    """What File > Open reads: :func:`read_layers`; with a 3D table, napari's current viewer (the one File >
    Open and ``napari FILE`` read into, and a script's only viewer) shows every z of it in its 2D view once its
    layers are added (:func:`~smlm_drift._napari.datasets.project_added_tables`).

    Notes
    -----
    A reader returns layer data, not the viewer, and napari draws Points only within the dims' slice of z (a
    thin one unless widened: a few of thousands of localizations), so the viewer is napari's current one.
    Reading into a viewer that is not current (a ``ViewerModel``, or a second window) leaves its slice as it is.
    """
    layers = read_layers(path)
    if any(kwargs["metadata"][TABLE_KEY].has_z for _, kwargs, _ in layers):
        from napari import current_viewer

        viewer = current_viewer()
        if viewer is not None:
            project_added_tables(viewer)
    return layers


def needs_pixel_size(path: str | os.PathLike) -> bool:
    """Whether `path` is a Picasso HDF5 file (camera pixels) whose companion YAML, which holds the pixel size, is
    missing or has no ``Pixelsize``: it is read only with a pixel size given."""
    from smlm_drift.io.picasso import read_picasso_yaml, yaml_path_for

    try:
        if detect_format(os.fspath(path)) != "picasso":
            return False
        yaml_path = yaml_path_for(os.fspath(path))
        if not os.path.isfile(yaml_path):
            return True
        docs = read_picasso_yaml(yaml_path)
    except (LocalizationFileError, OSError):
        return False  # the read itself says what is wrong
    return not any(isinstance(doc, dict) and doc.get("Pixelsize") is not None for doc in docs)


def _no_pixel_size_message(path: str) -> str:
    name = os.path.basename(path)
    return (f"{name} stores positions in camera pixels, and its companion {os.path.splitext(name)[0]}.yaml, which "
            f"holds the pixel size, is missing or has none: open it with '{OPEN_FILE_BUTTON}' in the Drift "
            "correction dock, which asks for the camera pixel size, or put the YAML file back beside it")


def read_layers(path: str | list[str], *, drop_invalid: bool = False, pixel_size_nm: float | None = None,
                missing_frames: str = "error") -> list[LayerDataTuple]:
    """Read each file into layer-data tuples, with the true drift of a simulation beside it.

    Raises our clear error for a broken file; rows without a valid position or frame raise
    :class:`~smlm_drift.errors.InvalidRowsError` with the fix in the viewer's words
    (:func:`invalid_rows_message`), or are dropped (with a warning) when `drop_invalid`.  A Picasso file
    without its pixel size (:func:`needs_pixel_size`) is read with `pixel_size_nm`, and refused in the viewer's
    words without one.  A table without a frame column raises :class:`~smlm_drift.errors.MissingFramesError`
    in the viewer's words (:func:`missing_frames_message`), or is read with `missing_frames` (``"row"``: a
    frame per row).
    """
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    layers: list[LayerDataTuple] = []
    for p in paths:
        given = None
        if needs_pixel_size(p):
            if pixel_size_nm is None:
                raise LocalizationFileError(_no_pixel_size_message(os.fspath(p)))
            given = pixel_size_nm
        try:
            locs = read_localizations(p, drop_invalid=drop_invalid, pixel_size_nm=given, missing_frames=missing_frames)
        except InvalidRowsError as exc:
            raise exc.with_message(invalid_rows_message(exc)) from exc
        except MissingFramesError as exc:
            raise MissingFramesError(missing_frames_message(os.fspath(p))) from exc
        stem = os.path.splitext(os.path.basename(p))[0]
        truth = _companion_truth(p, locs.frame_origin)
        layers.extend(table_layer_data(locs, name=stem, metadata={TRUTH_KEY: truth} if truth is not None else None))
    return layers


def missing_frames_message(path: str) -> str:
    """What File > Open reports for a table without a frame column: the fix in the viewer, then the command
    line's."""
    name = os.path.basename(path)
    stem, _ = os.path.splitext(name)
    return (f"{name} has no frame column: open it with '{OPEN_FILE_BUTTON}' in the Drift correction dock, which "
            f"offers to number its rows as consecutive frames, or convert it: smlm-drift convert {name} "
            f"{stem}_frames.csv --missing-frames row")


def missing_frames_question(path: str) -> str:
    """The question *Open file…* asks before it numbers the rows of a table without a frame column."""
    return (f"{os.path.basename(path)} has no frame column. Open it with its rows numbered as consecutive frames "
            "(one row per frame, as a tracking or bead export has them)? The file itself is not changed.")


def _first_bad(exc: InvalidRowsError) -> str:
    return f"file line {exc.first_line}" if exc.first_line is not None else f"row {exc.first_row}"


def invalid_rows_message(exc: InvalidRowsError) -> str:
    """What File > Open reports for a file with invalid rows: what is wrong, then the fix in the viewer (a
    notification shows the start only), then the command line's, the first bad row and the folder."""
    folder, name = os.path.split(os.path.abspath(exc.path))
    stem, ext = os.path.splitext(name)
    clean = f"{stem}_clean{ext if ext.lower() in ('.csv', '.hdf5') else '.csv'}"
    return (f"{exc.count:,} of {exc.total:,} rows of {name} {exc.problem}: open it with '{OPEN_FILE_BUTTON}' in "
            f"the Drift correction dock, which offers to drop them, or clean it: smlm-drift convert {name} {clean} "
            f"--drop-invalid (first at {_first_bad(exc)}; folder {folder})")


def drop_invalid_question(exc: InvalidRowsError) -> str:
    """The question *Open file…* asks before it drops the invalid rows of a file."""
    name = os.path.basename(exc.path)
    rows = "row" if exc.count == 1 else f"{exc.count:,} rows"
    return (f"{exc.count:,} of {exc.total:,} rows of {name} {exc.problem} (first at {_first_bad(exc)}). "
            f"Open the other {exc.total - exc.count:,}? The corrected table you save will not contain the {rows}.")


def _companion_truth(path: str, frame_origin: int):
    """The true drift written by ``smlm-drift simulate`` beside ``PREFIX_locs.csv`` (``PREFIX_drift.csv``)."""
    base, ext = os.path.splitext(path)
    if not base.endswith("_locs"):
        return None
    candidate = base[: -len("_locs")] + "_drift.csv"
    if not os.path.isfile(candidate):
        return None
    try:
        return read_drift_csv(candidate, frame_origin=frame_origin)
    except (ValueError, OSError):
        return None
