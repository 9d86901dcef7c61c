"""The Drift correction widget's status line: its text and colour (information, a warning, an error), the summary
of a finished run (its time, the RMSE against the truth, how far to trust it, its notes and every warning), and
which warnings and errors it shows for which run, so that a run reporting them again (the live preview after
each option change) does not notify them again (:class:`Notices`).
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterable, Sequence
from typing import Any

from magicgui.widgets import Label

from smlm_drift._napari.correction import Correction
from smlm_drift._napari.methods import ESTIMATE_ERROR_LABEL, in_widget_terms, method_label, method_short
from smlm_drift._napari.reader import OPEN_FILE_BUTTON
from smlm_drift._widgets._worker import warning_kind
from smlm_drift.estimators import METHODS
from smlm_drift.quality import NO_ERROR_ESTIMATE

__all__ = ["OPEN_A_FILE", "STATUS_COLOURS", "Notices", "grouped_warnings", "hint_text", "phase_in_words",
           "run_summary", "run_warnings", "set_level", "show_status"]

#: The status before any data set is open.
OPEN_A_FILE = f"Open a localization file ({OPEN_FILE_BUTTON} or File > Open) or a sample, then press Estimate."
#: Colours of the status line (napari's dark theme has no "error" legible on its background).
STATUS_COLOURS = {"info": "", "warning": "#e3b617", "error": "#ff6b6b"}


def set_level(label: Label, level: str) -> None:
    """Colour a text of the widget as information, a warning or an error."""
    colour = STATUS_COLOURS[level]
    label.native.setStyleSheet(f"color: {colour};" if colour else "")


def show_status(label: Label, text: str, level: str) -> None:
    """Show `text` in the status `label`, coloured by its `level`, the whole text also as its tooltip."""
    label.value = text
    set_level(label, level)
    label.tooltip = html.escape(text)


def phase_in_words(method: str, phase: str) -> str:
    """A phase of a run of `method`, naming the method it belongs to as the method list does ("SMSS-Bayes: EM
    iteration 2 of 6: reference density")."""
    if method in METHODS:
        if phase.startswith(f"{method}: "):
            phase = f"{method_short(method)}: {phase[len(method) + 2:]}"
        elif not phase.startswith(method):
            phase = f"{method_short(method)}: {phase}"
    return phase


def hint_text(hint: str, level: str, summary: str) -> tuple[str, str]:
    """The status text and level of a `hint` (another method chosen, the live preview waiting) while the status
    is at `level`: after a run with warnings, its `summary` (the warnings and their fixes) stays behind it."""
    if level == "warning" and summary:
        return f"{hint} The last run: {summary}", "warning"
    return hint, "info"


#: What :func:`grouped_warnings` adds to the first warning of a kind.
MORE_LIKE_IT = " (and {:,} more like it)"


def grouped_warnings(messages: Iterable[str]) -> list[str]:
    """`messages` with those of one kind (:func:`~smlm_drift._widgets._worker.warning_kind`: the same but for
    their numbers) given once, the first of them, with how many more there were."""
    first: dict[str, str] = {}
    count: dict[str, int] = {}
    for message in messages:
        kind = warning_kind(message)
        first.setdefault(kind, message)
        count[kind] = count.get(kind, 0) + 1
    return [m if count[k] == 1 else f"{m}{MORE_LIKE_IT.format(count[k] - 1)}" for k, m in first.items()]


def run_warnings(correction: Correction, during: Iterable[str] = ()) -> list[str]:
    """Every kind of warning of a run in the widget's words (:func:`grouped_warnings`): those reported `during`
    it (the estimator's), then the correction's own (the widget's checks)."""
    return grouped_warnings(in_widget_terms(w) for w in (*during, *correction.warnings))


#: The time to the corrected view is shown next to the estimate's when it is longer by at least this (s).
WAITED_SHOWN_S = 0.1


def run_summary(correction: Correction, current: Any, warnings: Sequence[str], *,
                waited_s: float | None = None) -> str:
    """The status after a finished run: method and time (with the error estimate's; `waited_s`, the seconds from
    Estimate to the corrected view, where longer: the live preview goes by it), the RMSE of the `current` trace
    (:class:`~smlm_drift._napari.results.DriftSeries`, or None) against the truth, the trust, the notes and the
    `warnings`, separated by semicolons (no empty field)."""
    result = correction.result
    total = result.quality.total_seconds if result.quality is not None else None
    with_error = f" ({total:.1f} s with the error estimate)" \
        if total is not None and result.quality.rmse_estimate_nm is not None else ""
    shown = result.seconds if total is None or result.quality.rmse_estimate_nm is None else total
    waited = f", {waited_s:.1f} s to the corrected view" \
        if waited_s is not None and waited_s >= shown + WAITED_SHOWN_S else ""
    parts = [f"{method_label(correction.method)}: {result.seconds:.2f} s{with_error}{waited}"
             if correction.method != "file" else f"drift from {correction.source or 'file'} applied"]
    if correction.truth is not None and current is not None and current.rmse_nm is not None:
        z = f", z {current.rmse_z_nm:.2f} nm" if current.rmse_z_nm is not None else ""
        parts.append(f"RMSE vs truth {current.rmse_nm:.2f} nm{z}")
    if result.quality is not None:
        trust = result.quality.trust_text()
        parts.append(f"{trust} (tick '{ESTIMATE_ERROR_LABEL}' for one)" if trust == NO_ERROR_ESTIMATE else trust)
    parts.extend(n for n in correction.notes if not n.startswith("Auto chose"))  # that one is under Method
    if warnings:
        parts.append(f"{len(warnings)} warning{'s' if len(warnings) > 1 else ''}: " + " | ".join(warnings))
    return "; ".join(p for p in parts if p)


class Notices:
    """The warnings (or the error) the status shows, and for which run: a data set and a method.

    A run of the same data set and method that reports one of them again (the live preview re-running after an
    option change, Estimate pressed again) does not notify it again: the status still shows it, and the
    notifications would stack up.  Another data set or method, or a new message, is notified.
    """

    def __init__(self) -> None:
        self.run: tuple[str, str] | None = None
        self.messages: frozenset[str] = frozenset()

    def shown(self, run: tuple[str, str], messages: Iterable[str]) -> None:
        """The status now shows `messages` (in the widget's words; the first of a kind, :func:`grouped_warnings`)
        of `run`."""
        more = re.compile(re.escape(MORE_LIKE_IT).replace(re.escape("{:,}"), r"[\d,]+") + "$")
        self.run, self.messages = run, frozenset(more.sub("", m) for m in messages)

    def forget(self) -> None:
        """The status no longer shows them (a cancelled run)."""
        self.run, self.messages = None, frozenset()

    def is_new(self, run: tuple[str, str], message: str) -> bool:
        """Whether `message` of `run` deserves a notification: the status does not show it for that run."""
        return run != self.run or message not in self.messages

    def notify(self, run: tuple[str, str], messages: Iterable[str]) -> None:
        """A napari warning notification of each of the warnings `messages` of `run` that is new."""
        from napari.utils.notifications import show_warning

        for message in messages:
            if self.is_new(run, message):
                show_warning(message)
