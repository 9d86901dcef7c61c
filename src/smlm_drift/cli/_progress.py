"""The estimators' ``progress(done, total)`` callback drawn with tqdm on stderr.

tqdm's own rules decide what is drawn: nothing when the stream is not a
terminal (log files, pipes: no ``\\r`` bars), and nothing for runs shorter than
``SHOW_AFTER_SECONDS``.
"""

from __future__ import annotations

import sys
from typing import TextIO

#: Seconds before the bar appears (short runs stay silent).
SHOW_AFTER_SECONDS = 1.0


class ProgressBar:
    """Callable ``(done, total)`` that drives a tqdm bar; ``close()`` when the work ends."""

    def __init__(
        self,
        label: str,
        *,
        stream: TextIO | None = None,
        enabled: bool = True,
        show_after_seconds: float = SHOW_AFTER_SECONDS,
    ) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.show_after_seconds = show_after_seconds
        self._bar = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        if self._bar is None:
            from tqdm import tqdm

            # disable=None: tqdm draws only on a terminal
            self._bar = tqdm(total=total, desc=self.label, file=self.stream, disable=None,
                             delay=self.show_after_seconds, leave=False, dynamic_ncols=True)
        if self._bar.total != total:  # a new phase with its own count
            self._bar.reset(total=total)
        self._bar.update(max(done, 0) - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
