"""Warnings of an inner estimation step passed on to the caller under the calling method's name."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["relay_warnings"]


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
