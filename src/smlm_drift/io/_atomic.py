"""Safe writes: a temporary file beside the target, renamed over it only when complete.

- An interrupted or failed write leaves the target as it was and removes its
  temporary file (also on SIGTERM, which the command line turns into an exception);
  temporaries a killed process left behind are removed by the next write to
  that folder once they are a day old.
- A new file gets the permissions ``0o666 & ~umask``; a replaced file keeps its
  mode (and, where allowed, its owner).
- A symbolic link is written through: the file it points to is replaced, the
  link stays.
- A target that exists but is not a regular file (``/dev/null``, ``/dev/stdout``,
  a FIFO) is never renamed over: text writers write into it directly, binary
  formats refuse it.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import time
from collections.abc import Iterator

from smlm_drift.errors import OutputPathError

__all__ = ["atomic_path", "atomic_pair", "folder_lock", "TEMP_PREFIX", "STALE_TEMP_SECONDS"]

#: Name prefix of our temporary files (hidden on Unix).
TEMP_PREFIX = ".smlm-drift-"
#: Temporaries of ours older than this (s) are leftovers of a killed run and are removed.
STALE_TEMP_SECONDS = 24 * 3600


def current_umask() -> int:
    """The process umask, read without changing it where the system allows (Linux ``/proc``)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # portable fallback: read by setting, then restore at once
    os.umask(mask)
    return mask


def resolve_target(path: str | os.PathLike) -> str:
    """The file a write to `path` must replace: symbolic links followed, folder checked."""
    path = os.fspath(path)
    target = os.path.realpath(path)
    folder = os.path.dirname(target)
    if not os.path.isdir(folder):
        raise OutputPathError(f"cannot write {path!r}: folder {os.path.dirname(os.path.abspath(path))!r} does not exist")
    if os.path.isdir(target):
        raise OutputPathError(f"cannot write {path!r}: it is a folder; give a file name inside it")
    return target


def is_special(target: str | os.PathLike) -> bool:
    """True when `target` exists and is not a regular file (device, FIFO, socket).

    Give the path as the user named it as well as its resolved form: ``/dev/stdout`` on a pipe resolves to
    ``/proc/PID/fd/pipe:[N]``, a name no file has, while the stat of ``/dev/stdout`` itself follows the link.
    """
    try:
        return not stat.S_ISREG(os.stat(target).st_mode)
    except (FileNotFoundError, NotADirectoryError):
        return False


def remove_stale_temporaries(folder: str, *, now: float | None = None) -> int:
    """Remove our own temporaries (``TEMP_PREFIX``, regular files owned by this user) older than a day."""
    now = time.time() if now is None else now
    removed = 0
    uid = os.geteuid() if hasattr(os, "geteuid") else None
    with contextlib.suppress(OSError), os.scandir(folder) as entries:
        for entry in entries:
            if not entry.name.startswith(TEMP_PREFIX):
                continue
            with contextlib.suppress(OSError):
                info = entry.stat(follow_symlinks=False)
                mine = uid is None or info.st_uid == uid
                if stat.S_ISREG(info.st_mode) and mine and now - info.st_mtime > STALE_TEMP_SECONDS:
                    os.remove(entry.path)
                    removed += 1
    return removed


def _new_temporary(target: str, suffix: str) -> str:
    """A temporary file beside `target`, with the mode (and owner) the finished file must have."""
    folder = os.path.dirname(target)
    remove_stale_temporaries(folder)
    fd, tmp = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=suffix, dir=folder)
    try:
        try:
            old = os.stat(target)
        except FileNotFoundError:
            os.fchmod(fd, 0o666 & ~current_umask())
        else:
            os.fchmod(fd, stat.S_IMODE(old.st_mode))
            if hasattr(os, "fchown"):
                with contextlib.suppress(OSError):  # only root may give a file to another user
                    os.fchown(fd, old.st_uid, old.st_gid)
    finally:
        os.close(fd)
    return tmp


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None, stream: bool = True) -> Iterator[str]:
    """Yield a path to write to; on success it replaces `path` in one rename.

    Parameters
    ----------
    path : path-like
        The target.
    suffix : str, optional
        Suffix of the temporary file (default the target's extension).
    stream : bool
        Whether the format can be written into a non-regular target (a device or
        FIFO) directly; binary formats that seek (HDF5) pass False and such a
        target is refused.

    Raises
    ------
    OutputPathError
        The folder does not exist, the target is a folder, or a non-regular
        target for a format that cannot be streamed.
    """
    display = os.fspath(path)
    target = resolve_target(path)
    if is_special(display) or is_special(target):
        if not stream:
            raise OutputPathError(
                f"cannot write {display!r}: it is not a regular file (a device or pipe) and this format needs one; "
                "give the path of a regular file"
            )
        yield display  # written in place, by the name given (/dev/stdout on a pipe): never rename over a device
        return
    tmp = _new_temporary(target, os.path.splitext(target)[1] if suffix is None else suffix)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


@contextlib.contextmanager
def folder_lock(folder: str, *, blocking: bool = True) -> Iterator[None]:
    """Exclusive advisory lock on a folder (``flock``) among writers of this package; no lock file is made.

    Without ``fcntl`` (Windows) this is a no-op.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on POSIX
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_pair(first: str | os.PathLike, second: str | os.PathLike) -> Iterator[tuple[str, str]]:
    """Write two files as one unit (Picasso's ``.hdf5`` and its ``.yaml``).

    Both are written to temporaries; then, under :func:`folder_lock` so that
    racing writers cannot interleave, `first` is renamed into place and `second`
    last.  If the second rename fails, `first` is restored from a hard-link
    backup taken just before (or removed if it did not exist), so the pair on
    disk is always the old one or the new one.
    """
    targets = [resolve_target(first), resolve_target(second)]
    for shown, target in zip((first, second), targets):
        if is_special(shown) or is_special(target):
            raise OutputPathError(f"cannot write {os.fspath(shown)!r}: it is not a regular file; give a regular file path")
    temps: list[str] = []
    try:
        for target in targets:
            temps.append(_new_temporary(target, os.path.splitext(target)[1]))
        yield temps[0], temps[1]
        with folder_lock(os.path.dirname(targets[0])):
            _commit_pair(temps, targets)
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                os.remove(tmp)


def _commit_pair(temps: list[str], targets: list[str]) -> None:
    backup = None
    if os.path.exists(targets[0]):
        backup = tempfile.mktemp(prefix=TEMP_PREFIX, suffix=".bak", dir=os.path.dirname(targets[0]))
        try:
            os.link(targets[0], backup)
        except OSError:  # no hard links on this file system: keep the old file by renaming it aside
            os.replace(targets[0], backup)
    try:
        os.replace(temps[0], targets[0])
        os.replace(temps[1], targets[1])
    except BaseException:
        if backup is not None:
            os.replace(backup, targets[0])
        elif os.path.exists(targets[0]) and not os.path.exists(temps[0]):
            os.remove(targets[0])
        raise
    finally:
        if backup is not None:
            with contextlib.suppress(FileNotFoundError):
                os.remove(backup)
