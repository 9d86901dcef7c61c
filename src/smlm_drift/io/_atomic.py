"""Atomic writes: write to a temporary file beside the target, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator


class OverwriteError(FileExistsError):
    """Raised when a writer would replace the file the table was read from."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[str]:
    """Yield a temporary path in the target's folder; rename it to `path` on success.

    On any exception the temporary file is removed and `path` is left as it was,
    so an interrupted write never leaves a partial file under the target name.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"cannot write {path!r}: folder {folder!r} does not exist")
    suffix = os.path.splitext(path)[1] if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=".smlm-drift-", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def check_not_source(path: str | os.PathLike, source_paths: list[str], *, overwrite: bool) -> None:
    """Refuse to replace the file a table was read from unless ``overwrite=True``."""
    if overwrite or not os.path.exists(path):
        return
    target = os.path.realpath(path)
    for src in source_paths:
        if src and os.path.exists(src) and os.path.realpath(src) == target:
            raise OverwriteError(
                f"refusing to overwrite {os.fspath(path)!r}, the file these localizations were read from; "
                "write to a new file or pass overwrite=True (--overwrite on the command line)"
            )
