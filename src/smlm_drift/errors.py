"""The errors a user can fix: each message names the file or parameter, the value and the fix.

The command line turns these (and ``OSError``, and the ``ValueError`` of a
parameter check) into a one-line ``smlm-drift: error: ...`` with exit code 1.
Any other exception (``TypeError``, ``KeyError``, ``IndexError``, ...) is a bug
in this package and exits with code 3 and a request to report it.
"""

from __future__ import annotations

__all__ = [
    "LocalizationFileError",
    "DriftFileError",
    "DriftCoverageError",
    "OverwriteError",
    "OutputPathError",
    "InsufficientDataError",
    "DataSufficiencyWarning",
]


class LocalizationFileError(ValueError):
    """A localization file that cannot be read as asked; the message says why and how to fix it."""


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
