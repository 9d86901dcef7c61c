"""Output paths checked before any work: writable, not a file being read, not written twice."""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping

from smlm_drift.errors import OutputPathError, OverwriteError
from smlm_drift.io._atomic import is_special, resolve_target

__all__ = ["same_file", "check_not_source", "check_output_paths"]


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one file: through symbolic and hard links when both exist, else by resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def check_not_source(path: str | os.PathLike, source_paths: Collection[str | None], *, overwrite: bool) -> None:
    """Refuse to replace a file the table was read from (or its companion) unless ``overwrite=True``."""
    if overwrite:
        return
    for src in source_paths:
        if src and os.path.exists(src) and same_file(path, src):
            raise OverwriteError(
                f"refusing to overwrite {os.fspath(path)!r}: it is {os.fspath(src)!r}, a file these localizations "
                "were read from; write to a new file or pass overwrite=True (--overwrite on the command line)"
            )


def check_output_paths(
    outputs: Mapping[str, str | os.PathLike | None],
    *,
    inputs: Mapping[str, str | os.PathLike | None],
    replaceable: Collection[str] = (),
    overwrite: bool = False,
    binary: Collection[str] = (),
    overwrite_hint: str = "--overwrite",
) -> None:
    """Check every output of a command before it starts working.

    Parameters
    ----------
    outputs : mapping of label to path
        What the command will write, e.g. ``{"-o": "out.csv", "--save-drift": "d.csv"}``;
        None entries are skipped.
    inputs : mapping of label to path
        Every file the command reads (the table, its companion YAML, a drift file).
    replaceable : collection of labels
        Outputs that may replace an input when `overwrite` is True (the corrected
        table may replace the table it corrects; a drift file never replaces an input).
    overwrite : bool
        The user allowed it (``--overwrite``).
    binary : collection of labels
        Outputs in a format that needs a regular file (HDF5): a device or pipe is refused.
    overwrite_hint : str
        How the user allows replacing an input, for the message.

    Raises
    ------
    OutputPathError
        A missing folder, a folder as target, a device for a binary format.
    OverwriteError
        An output that is one of the inputs (symbolic and hard links included)
        or the same file as another output.
    """
    chosen = {label: os.fspath(p) for label, p in outputs.items() if p is not None}
    read = {label: os.fspath(p) for label, p in inputs.items() if p is not None and os.path.exists(p)}
    for label, path in chosen.items():
        target = resolve_target(path)
        special = is_special(path) or is_special(target)  # a device or pipe is written in place, not in its folder
        if special and not os.access(path, os.W_OK):
            raise OutputPathError(f"cannot write {path!r} ({label}): it is not writable")
        if not special and not os.access(os.path.dirname(target), os.W_OK):
            raise OutputPathError(f"cannot write {path!r} ({label}): folder {os.path.dirname(target)!r} is not writable")
        if label in binary and special:
            raise OutputPathError(
                f"cannot write {path!r} ({label}): it is not a regular file (a device or pipe) and this format "
                "needs one; give the path of a regular file"
            )
        for source_label, source in read.items():
            if same_file(path, source) and not (overwrite and label in replaceable):
                hint = f" or pass {overwrite_hint}" if label in replaceable else ""
                same = os.path.abspath(path) == os.path.abspath(source)
                what = f"the {source_label}" if same else f"{source!r} (the same file by a link), the {source_label}"
                raise OverwriteError(
                    f"refusing to overwrite {path!r} ({label}): it is {what} this command reads; write to a new "
                    f"file{hint}"
                )
    labels = list(chosen)
    for i, first in enumerate(labels):
        for second in labels[i + 1 :]:
            if same_file(chosen[first], chosen[second]):
                raise OverwriteError(
                    f"{first} {chosen[first]!r} and {second} {chosen[second]!r} are the same file; give each output "
                    "its own path"
                )

