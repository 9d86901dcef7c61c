"""Running a job in a napari ``thread_worker`` with phase-wise progress, warnings and a cancel that cancels.

A job is a generator function ``job(progress)``: it runs the compute tier (which calls
``progress(done, total, phase)`` at its checkpoints) and yields what the GUI should show as soon as it is
ready (the correction first, the FRC after).  Every signal of the worker is connected: ``yielded`` to the
widget's handler, ``warned`` to a napari warning notification and the widget's status line (each distinct
message of a run once), ``errored`` to an error notification and status, ``finished`` to going idle.  A widget
may hold back a notification its status already shows (``notify``).

The worker is superqt's (the one napari's ``thread_worker`` wraps) rather than napari's own: napari's relays
warnings to its notification manager, which shows a message only the first time in a session - the second
run with the same warning would look clean.  Here every run shows its warnings.

Cancel makes the widget idle at once and the job's next checkpoint raise :class:`Cancelled`; the worker
ends there and whatever it would still have yielded is dropped.  Each cancel is recorded
(:class:`CancelRecord`) with the phase it hit and the checkpoints and seconds it took to stop.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any

from qtpy.QtCore import QObject, Signal

from smlm_drift._napari.methods import in_widget_terms
from smlm_drift.estimators.common.messages import warning_kind

__all__ = ["Cancelled", "CancelRecord", "JobRunner", "PROGRESS_INTERVAL_S", "warning_kind"]

#: Progress reaches the GUI at most this often (s) within a phase; a new phase is always sent at once.
#: Checkpoints in compiled loops can come every microsecond; each would otherwise be a queued Qt event.
PROGRESS_INTERVAL_S = 0.05


class Cancelled(Exception):
    """Raised at the job's first checkpoint after the user pressed Cancel."""


@dataclass
class CancelRecord:
    """How one cancelled run stopped.

    Attributes
    ----------
    phase_at_cancel : str
        The phase last reported when Cancel was pressed.
    stopped_in : str or None
        The phase of the checkpoint that raised (None while the worker is still running to it, or when the
        job ended before reaching another checkpoint).
    checkpoints_after_cancel : int
        Checkpoints the job reached after Cancel: 1 when it stopped at the next one.
    seconds_to_checkpoint, seconds_to_end : float or None
        From Cancel to that checkpoint, and to the end of the worker thread.
    """

    phase_at_cancel: str
    stopped_in: str | None = None
    checkpoints_after_cancel: int = 0
    seconds_to_checkpoint: float | None = None
    seconds_to_end: float | None = None
    requested_at: float = 0.0


class _Signals(QObject):
    progress = Signal(int, int, str)


class JobRunner(QObject):
    """One job at a time for one widget.

    Parameters
    ----------
    on_progress : callable(done, total, phase)
        Called in the GUI thread.
    """

    def __init__(self, *, on_progress: Callable[[int, int, str], None]) -> None:
        super().__init__()
        self._signals = _Signals()
        self._signals.progress.connect(on_progress)
        self.worker: Any = None
        self._cancel: threading.Event | None = None
        self._phase = ""
        #: workers cancelled but still running to their next checkpoint
        self.stopping: list[Any] = []
        self.cancels: list[CancelRecord] = []
        self.checkpoints = 0

    @property
    def busy(self) -> bool:
        """Whether a run the widget waits for is going on (False at once after Cancel)."""
        return self.worker is not None

    @property
    def alive(self) -> bool:
        """Whether any worker thread of this runner is still running (a cancelled one included)."""
        return self.worker is not None or bool(self.stopping)

    def start(
        self,
        job: Callable[[Callable[..., None]], Generator[Any, None, None]],
        *,
        on_yield: Callable[[Any], None],
        on_warning: Callable[[str], None],
        on_error: Callable[[BaseException], None],
        on_done: Callable[[], None],
        notify: Callable[[str], bool] | None = None,
    ) -> None:
        """Run `job` in a worker thread; handlers are called in the GUI thread, only for the current run.

        `notify` tells whether a warning or an error (bad input), in the widget's words, is shown as a napari
        notification as well (by default every one is); the handlers get it either way.
        """
        from superqt.utils import create_worker

        self.cancel()
        cancel = threading.Event()
        record: list[CancelRecord] = []
        emit = self._signals.progress.emit
        last = {"phase": None, "time": 0.0}
        self._cancel = cancel
        self._phase = ""
        self.checkpoints = 0

        def progress(done: int, total: int, phase: str = "") -> None:
            self.checkpoints += 1
            if cancel.is_set():
                if record:
                    r = record[0]
                    r.checkpoints_after_cancel += 1
                    if r.stopped_in is None:
                        r.stopped_in = phase
                        r.seconds_to_checkpoint = time.perf_counter() - r.requested_at
                raise Cancelled
            self._phase = phase
            now = time.perf_counter()
            if phase != last["phase"] or now - last["time"] >= PROGRESS_INTERVAL_S or done >= total:
                last["phase"], last["time"] = phase, now
                emit(int(done), int(total), str(phase))

        def run() -> Generator[Any, None, None]:
            try:
                yield from job(progress)
            except Cancelled:
                return

        worker = create_worker(run, _start_thread=False, _ignore_errors=True)  # errored is connected below
        worker.cancel_record = record

        def current() -> bool:  # a cancelled or replaced run reports nothing
            return self.worker is worker and not cancel.is_set()

        def yielded(value: Any) -> None:
            if current():
                on_yield(value)

        shown: set[str] = set()
        kinds: set[str] = set()

        def warned(args: tuple) -> None:
            from napari.utils.notifications import show_warning

            message = str(args[0])
            if current() and message not in shown:
                shown.add(message)
                words = in_widget_terms(message)  # the controls' labels, as the dock shows it
                new_kind = warning_kind(message) not in kinds  # one notification per kind, not hundreds
                kinds.add(warning_kind(message))
                if new_kind and (notify is None or notify(words)):
                    show_warning(words)
                on_warning(message)

        def errored(exc: BaseException) -> None:
            from napari.utils.notifications import notification_manager, show_error

            if current():
                self.worker = None
                if isinstance(exc, ValueError | OSError):  # bad input: the message says what to fix
                    words = in_widget_terms(str(exc))
                    if notify is None or notify(words):
                        show_error(words)
                else:  # a bug: napari's error notification, with the traceback
                    notification_manager.receive_error(type(exc), exc, exc.__traceback__)
                on_error(exc)

        def finished() -> None:
            if record and record[0].seconds_to_end is None:
                record[0].seconds_to_end = time.perf_counter() - record[0].requested_at
            if worker in self.stopping:
                self.stopping.remove(worker)
            if self.worker is worker:
                self.worker = None
                if not cancel.is_set():
                    on_done()

        worker.yielded.connect(yielded)
        worker.warned.connect(warned)
        worker.errored.connect(errored)
        worker.finished.connect(finished)
        self.worker = worker
        worker.start()

    def cancel(self) -> CancelRecord | None:
        """Stop the current run: the widget may go idle at once; the worker stops at its next checkpoint."""
        worker = self.worker
        if worker is None or self._cancel is None:
            return None
        record = CancelRecord(phase_at_cancel=self._phase, requested_at=time.perf_counter())
        worker.cancel_record.append(record)
        self.cancels.append(record)
        self._cancel.set()
        self.worker = None
        self.stopping.append(worker)
        return record
