"""The errors a user can fix: each message names the file or parameter, the value and the fix.

The command line turns these (and ``OSError``, and the ``ValueError`` of a
parameter check) into a one-line ``smlm-drift: error: ...`` with exit code 1.
Any other exception (``TypeError``, ``KeyError``, ``IndexError``, ...) is a bug
in this package and exits with code 3 and a request to report it.
"""

from __future__ import annotations

__all__ = [
    "LocalizationFileError",
    "InvalidRowsError",
    "MissingFramesError",
    "DriftFileError",
    "DriftCoverageError",
    "OverwriteError",
    "OutputPathError",
    "InsufficientDataError",
    "DataSufficiencyWarning",
]


class LocalizationFileError(ValueError):
    """A localization file that cannot be read as asked; the message says why and how to fix it."""


class MissingFramesError(LocalizationFileError):
    """A table with positions but no frame column; reading it again with ``missing_frames="row"`` (a frame per
    row) or ``"zero"`` (all in one frame) opens it.  The widgets recognise it and ask."""


class InvalidRowsError(LocalizationFileError):
    """Rows of a localization file that cannot be localizations (a missing or non-finite position or frame, a
    frame out of range); reading it again with ``drop_invalid=True`` drops them.

    Callers that can offer to drop the rows (the widgets) recognise this error and ask, from its attributes.

    Attributes
    ----------
    path : str
        The file.
    count : int
        Invalid rows.
    total : int
        Rows of the file's table (the invalid ones included).
    problem : str
        What is wrong with them, in words following "rows" ("have no valid x/y or frame").
    first_row : int
        1-based data row of the first one (the header not counted).
    first_line : int or None
        Its 1-based line in a text file (header and blank lines counted); None for binary files.
    """

    def __init__(self, message: str, *, path: str, count: int, total: int, problem: str, first_row: int,
                 first_line: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.count = count
        self.total = total
        self.problem = problem
        self.first_row = first_row
        self.first_line = first_line

    def __reduce__(self):  # the keyword-only attributes survive pickling (errors of batch worker processes)
        return _rebuild_invalid_rows, (type(self), str(self), self._attributes())

    def _attributes(self) -> dict:
        return {"path": self.path, "count": self.count, "total": self.total, "problem": self.problem,
                "first_row": self.first_row, "first_line": self.first_line}

    def with_message(self, message: str) -> InvalidRowsError:
        """The same rows with another message (the napari reader states the fix in the viewer's words)."""
        return type(self)(message, **self._attributes())


def _rebuild_invalid_rows(cls: type, message: str, attributes: dict) -> InvalidRowsError:
    return cls(message, **attributes)


class DriftFileError(ValueError):
    """A drift CSV that cannot be read (missing columns, non-numeric or fractional frames, ...)."""


class DriftCoverageError(ValueError):
    """A drift that does not cover the frames of the localizations it is applied to."""


class OverwriteError(FileExistsError):
    """A write that would replace a file the command read, or another of its outputs."""


class OutputPathError(OSError):
    """An output path that cannot be written (no such folder, a folder, a device for a binary format, ...)."""


class InsufficientDataError(ValueError):
    """Data that cannot support a drift estimate at all (any answer would be noise); the message gives the
    numbers and what would help (more localizations, another method)."""


class DataSufficiencyWarning(UserWarning):
    """Data that support the estimate only weakly; the message gives the numbers and the fix."""
