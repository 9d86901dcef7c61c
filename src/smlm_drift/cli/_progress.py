"""A progress bar on stderr that appears only for runs longer than a second."""

from __future__ import annotations

import sys
import time
from typing import TextIO

#: Seconds before the bar appears (short runs stay silent).
SHOW_AFTER_SECONDS = 1.0


class ProgressBar:
    """Callable ``(done, total)`` that draws ``label [#####     ] 42%`` on a TTY-like stream."""

    def __init__(self, label: str, *, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.start = time.perf_counter()
        self.shown = False
        self.last_draw = 0.0

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        now = time.perf_counter()
        if now - self.start < SHOW_AFTER_SECONDS or (now - self.last_draw < 0.1 and done < total):
            return
        width = 30
        filled = int(width * done / total)
        self.stream.write(f"\r{self.label} [{'#' * filled}{' ' * (width - filled)}] {100 * done / total:3.0f}%")
        self.stream.flush()
        self.shown = True
        self.last_draw = now

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
