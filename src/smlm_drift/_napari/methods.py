"""The methods in words, for pickers and status lines, and why ``auto`` chose what it chose.

Labels name what a method does, with the short name a user finds in papers and in docs/algorithms.md.
"""

from __future__ import annotations

import functools
import re

from smlm_drift.estimators.auto import (
    AUTO_SMSS_BAYES_MAX_LOCS,
    AUTO_TRACKS_ON_TIME_FRAMES,
    estimated_on_time_frames,
    resolve_auto,
)
from smlm_drift.table import LocalizationTable

__all__ = ["METHOD_LABELS", "method_label", "method_short", "method_choices", "auto_choice", "AUTO_RULE",
           "in_widget_terms", "ESTIMATE_ERROR_LABEL"]

#: Method name -> label in words (the short name in brackets).
METHOD_LABELS: dict[str, str] = {
    "auto": "Automatic (chosen from the data)",
    "rcc": "Cross-correlation (RCC)",
    "mcc": "Cross-correlation, all pairs (MCC)",
    "dcc": "Cross-correlation, to the first segment (DCC)",
    "smss-bayes": "Bayesian shift smoother (SMSS-Bayes)",
    "smss2d": "Shift matrix, 2D likelihood (SMSS 2D)",
    "smss1d": "Shift matrix, x and y projections (SMSS 1D)",
    "plss-tracks": "Tracks / fiducials (PLSS tracks)",
    "plss": "Frame-to-frame links (PLSS)",
}

#: The drift widget's checkbox of the split-half error (``quality=True`` / ``--report`` elsewhere).
ESTIMATE_ERROR_LABEL = "Estimate the error"
#: What auto does, in words (before a run, when the data have not been looked at yet).
AUTO_RULE = (
    f"Auto looks at the data: tracks (PLSS tracks) when molecules stay on for >= {AUTO_TRACKS_ON_TIME_FRAMES:g} "
    f"frames on average (beads, DNA-PAINT); otherwise the Bayesian shift smoother up to "
    f"{AUTO_SMSS_BAYES_MAX_LOCS / 1e6:g} M localizations; cross-correlation (RCC) above that."
)


def method_label(method: str) -> str:
    """The method in words (its name when it has no label)."""
    return METHOD_LABELS.get(method, method)


def method_short(method: str) -> str:
    """The short name of a method (``"RCC"``, ``"SMSS-Bayes"``), for legends."""
    label = method_label(method)
    return label[label.rindex("(") + 1: -1] if label.endswith(")") and method != "auto" else label


@functools.cache
def _option_labels() -> dict[str, str]:
    """Option name -> the label of its control, over every method (names with an underscore only: a plain
    word in a message is not taken for an option)."""
    from smlm_drift.estimators.registry import METHODS, method_options

    return {spec.name: spec.label for m in METHODS for spec in method_options(m) if "_" in spec.name}


def in_widget_terms(text: str) -> str:
    """A message of the engine in the words of the widget: a leading ``"plss-tracks: "`` as the method's
    short name (``"PLSS tracks: "``), each option name as its control's label with the name after it
    (``"segment_frames"`` -> ``"'Segment length' (segment_frames)"``; ``"(segment_frames)"`` ->
    ``"('Segment length', segment_frames)"``), so that the fix a message names can be found among the
    controls."""
    for method in METHOD_LABELS:
        if method != "auto" and text.startswith(f"{method}: "):
            text = f"{method_short(method)}: {text[len(method) + 2:]}"
            break
    # the split-half error is a checkbox here, not an argument or a flag
    text = text.replace("quality=True / --report", f"'{ESTIMATE_ERROR_LABEL}'")
    labels = _option_labels()
    pattern = _option_pattern()
    if pattern is None:
        return text

    def labelled(match: re.Match) -> str:
        if match.group(1):  # "(name)"
            return f"('{labels[match.group(1)]}', {match.group(1)})"
        return f"'{labels[match.group(2)]}' ({match.group(2)})"

    return pattern.sub(labelled, text)


@functools.cache
def _option_pattern() -> re.Pattern | None:
    """Every option name, in parentheses (group 1) or alone (group 2); compiled once (the phase line calls
    :func:`in_widget_terms` at every progress checkpoint)."""
    labels = _option_labels()
    if not labels:
        return None
    names = "|".join(map(re.escape, sorted(labels, key=len, reverse=True)))
    return re.compile(r"\((" + names + r")\)|(?<!\w)(" + names + r")(?!\w)")


def method_choices(methods: list[str] | tuple[str, ...]) -> list[tuple[str, str]]:
    """(label, name) pairs for a combo box: auto first (when given), then in the order of METHOD_LABELS."""
    order = list(METHOD_LABELS)
    ranked = sorted(methods, key=lambda m: order.index(m) if m in order else len(order))
    return [(method_label(m), m) for m in ranked]


def auto_choice(locs: LocalizationTable) -> tuple[str, str]:
    """The method ``auto`` runs on `locs` (:func:`~smlm_drift.estimators.auto.resolve_auto`) and why, in words.

    Measures the mean on-time (:func:`~smlm_drift.estimators.auto.estimated_on_time_frames`) as the rule does;
    costs one frame-to-frame linking of the table.
    """
    method = resolve_auto(locs)
    n = len(locs)
    if n and locs.last_frame == locs.first_frame:
        return method, (f"Auto chose {method_label(method)}: all localizations are in one frame, so there is no "
                        "drift to follow (it returns zero drift).")
    on_time = estimated_on_time_frames(locs)
    if method == "plss-tracks":
        why = (f"mean on-time {on_time:.1f} frames >= {AUTO_TRACKS_ON_TIME_FRAMES:g}: molecules stay on long "
               "enough to be followed as tracks")
    elif method == "smss-bayes":
        why = (f"mean on-time {on_time:.1f} frames < {AUTO_TRACKS_ON_TIME_FRAMES:g} (blinking, not tracks) and "
               f"{n:,} localizations <= {AUTO_SMSS_BAYES_MAX_LOCS / 1e6:g} M")
    else:
        why = (f"mean on-time {on_time:.1f} frames < {AUTO_TRACKS_ON_TIME_FRAMES:g} and {n:,} localizations > "
               f"{AUTO_SMSS_BAYES_MAX_LOCS / 1e6:g} M: cross-correlation is fast at any size")
    return method, f"Auto chose {method_label(method)}: {why}."
