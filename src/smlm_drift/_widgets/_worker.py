"""Running an estimate in a worker thread with progress and cancellation."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from qtpy.QtCore import QObject, Signal

__all__ = ["Cancelled", "EstimateRunner"]


class Cancelled(Exception):
    """Raised inside the worker when the user cancelled the run."""


class _Signals(QObject):
    progress = Signal(int, int)


class EstimateRunner(QObject):
    """Start ``func(progress=callback)`` in a napari worker; one run at a time.

    ``on_done(result)``, ``on_error(exc)`` and ``on_cancelled()`` are called in the
    GUI thread.  :meth:`cancel` makes the next progress call raise
    :class:`Cancelled`, so the estimator stops at its next checkpoint.
    """

    def __init__(self, *, on_progress: Callable[[int, int], None]) -> None:
        super().__init__()
        self._signals = _Signals()
        self._signals.progress.connect(on_progress)
        self.worker = None
        self._cancel: threading.Event | None = None

    @property
    def running(self) -> bool:
        return self.worker is not None

    def start(self, func: Callable[..., Any], *, on_done, on_error, on_cancelled) -> None:
        from napari.qt.threading import create_worker

        self.cancel()
        cancel = threading.Event()
        self._cancel = cancel
        emit = self._signals.progress.emit

        def progress(done: int, total: int) -> None:
            if cancel.is_set():
                raise Cancelled
            emit(int(done), int(total))

        def run() -> Any:
            return func(progress=progress)

        worker = create_worker(run, _start_thread=False, _ignore_errors=True)

        def finished(*_: Any) -> None:
            if self.worker is worker:
                self.worker = None

        def current() -> bool:  # a run replaced by a newer one reports nothing
            return self.worker is worker

        def returned(result: Any) -> None:
            if not current():
                return
            if cancel.is_set():
                on_cancelled()
            else:
                on_done(result)

        def errored(exc: BaseException) -> None:
            if not current():
                return
            if isinstance(exc, Cancelled) or cancel.is_set():
                on_cancelled()
            else:
                on_error(exc)

        worker.returned.connect(returned)
        worker.errored.connect(errored)
        worker.finished.connect(finished)
        self.worker = worker
        worker.start()

    def cancel(self) -> None:
        """Ask the running estimate (if any) to stop; its result will be ignored."""
        if self._cancel is not None:
            self._cancel.set()
