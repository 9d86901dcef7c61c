"""Reading estimator options typed as text (command line, widget fields)."""

from __future__ import annotations

import re

__all__ = ["parse_option_value", "text_options"]


def text_options(method: str) -> list:
    """The options of `method` that can be typed as text (arrays and results passed from Python are not)."""
    from smlm_drift.estimators.registry import method_options

    return [o for o in method_options(method) if "ndarray" not in o.annotation and o.annotation != "DriftResult"]


def parse_option_value(text: str, annotation: str, name: str) -> object:
    """Convert the text of an option (command line, widget field) to the type its annotation names.

    ``"auto"``/``"none"`` give the data-derived default where the option allows it.
    """
    flag = f"--{name.replace('_', '-')}"
    if text.lower() in ("none", "auto") and ("None" in annotation or "auto" in annotation):
        return None if text.lower() == "none" or "auto" not in annotation else "auto"
    choices = re.findall(r"'([^']+)'|\"([^\"]+)\"", annotation)
    literals = [a or b for a, b in choices]
    if literals and text in literals:
        return text
    if annotation.strip() == "str" or annotation.startswith("str |"):
        return text
    try:
        if "bool" in annotation:
            if text.lower() in ("1", "true", "yes"):
                return True
            if text.lower() in ("0", "false", "no"):
                return False
            raise ValueError
        if "int" in annotation and "float" not in annotation:
            return int(text)
        if "float" in annotation:
            return float(text)
    except ValueError:
        pass
    words = []
    if "bool" in annotation:
        words.append("true/false")
    elif "int" in annotation and "float" not in annotation:
        words.append("a whole number")
    elif "float" in annotation:
        words.append("a number")
    words.extend(literals)
    raise ValueError(f"{flag}: cannot use {text!r}; expected {' or '.join(words) or annotation}")
