"""Progress and cancellation: the callback every estimator takes.

An estimator calls ``progress(done, total)`` at checkpoints in every phase of its work; a callback that
takes a third argument also gets the phase in words (``"smss-bayes: EM iteration 2 of 6"``).  Raising
from the callback cancels the estimate: the exception propagates to the caller, nothing is returned and
nothing is written.  Checkpoints cost a function call; they sit in every loop that can take long.
"""

from __future__ import annotations

import inspect
import weakref
from collections.abc import Callable
from typing import Any

__all__ = ["Progress", "report", "prefixed"]

#: ``progress(done, total)`` or ``progress(done, total, phase)``; raise from it to cancel.
Progress = Callable[..., Any] | None


#: Whether each callback takes the phase, read from its signature once per callback (``inspect.signature``,
#: 15-30 us, ran at each of the hundreds of checkpoints of an estimate).
_TAKES_PHASE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _takes_phase(callback: Callable[..., Any]) -> bool:
    try:
        return _TAKES_PHASE[callback]
    except (KeyError, TypeError):  # not seen yet, or not weakly referable / not hashable
        pass
    takes = _signature_takes_phase(callback)
    try:
        _TAKES_PHASE[callback] = takes
    except TypeError:  # read again at the next checkpoint
        pass
    return takes


def _signature_takes_phase(callback: Callable[..., Any]) -> bool:
    try:
        parameters = list(inspect.signature(callback).parameters.values())
    except (TypeError, ValueError):
        return False
    positional = [p for p in parameters if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return len(positional) >= 3 or any(p.kind is p.VAR_POSITIONAL for p in parameters)


def report(progress: Progress, done: int, total: int, phase: str) -> None:
    """Call `progress` at a checkpoint (nothing when it is None); with the phase if it takes one."""
    if progress is None:
        return
    if _takes_phase(progress):
        progress(done, total, phase)
    else:
        progress(done, total)


def prefixed(progress: Progress, prefix: str) -> Progress:
    """A callback for an inner step (a first pass) whose phases are reported as ``"{prefix}: {phase}"``."""
    if progress is None:
        return None

    def inner(done: int, total: int, phase: str = "") -> None:
        report(progress, done, total, f"{prefix}: {phase}" if phase else prefix)

    return inner
