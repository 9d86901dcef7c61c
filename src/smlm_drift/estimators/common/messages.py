"""Warnings of an inner estimation step passed on to the caller under the calling method's name, and the kind of a
warning (its text without its numbers), by which the command line and the widgets group them."""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["relay_warnings", "warning_kind"]


def warning_kind(message: str) -> str:
    """What `message` says without its numbers: warnings of one kind (the same check on another segment or
    frame range, "segment of frames 20..21 had only 2 localizations") are shown once per run, counted."""
    return re.sub(r"\d+(?:[.,]\d+)*", "#", message)


@contextmanager
def relay_warnings(prefix: str, *, stacklevel: int = 4,
                   rewrite: Callable[[str], str] | None = None) -> Iterator[None]:
    """Re-issue every warning raised inside the block as ``"{prefix}: {message}"``, same category.

    An estimator that runs another one as a first pass wraps the call in this: the user sees that the
    warning came from that step of *their* method, not from a method they did not ask for; nothing is
    swallowed.  The same message is issued once.  `rewrite` (message -> message) may restate a message in the
    caller's terms (what the inner step's result means for the caller).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    seen: set[str] = set()
    for w in caught:
        text = f"{prefix}: {w.message if rewrite is None else rewrite(str(w.message))}"
        if text in seen:
            continue
        seen.add(text)
        warnings.warn(text, w.category if issubclass(w.category, Warning) else UserWarning, stacklevel=stacklevel)
