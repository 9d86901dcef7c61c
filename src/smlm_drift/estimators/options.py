"""Reading estimator options typed as text (the command line), from their :class:`OptionSpec`."""

from __future__ import annotations

import math

from smlm_drift.estimators.common.option import Option, within_limits
from smlm_drift.estimators.registry import OptionSpec, method_options

__all__ = ["parse_option_value", "text_options"]

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def text_options(method: str) -> list[OptionSpec]:
    """The options of `method` that can be given as text (arrays and results passed from Python are not)."""
    return [o for o in method_options(method) if o.kind != "other"]


def parse_option_value(text: str, spec: OptionSpec) -> object:
    """Convert the text of an option to its type; ``ValueError`` naming the flag, the text and what is
    expected.

    ``"auto"`` (or ``"none"``) gives the data-derived default where the option has one; a word the option
    allows (``"auto"`` of ``rmax_nm``, ``"linear"`` of ``interpolation``) is passed as it is; numbers are
    checked against the option's limits.
    """
    flag = f"--{spec.name.replace('_', '-')}"
    word = text.strip().lower()
    for choice in spec.choices:
        if isinstance(choice, str) and word == choice.lower():
            return choice
    if spec.optional and word in ("auto", "none"):
        return None
    if spec.kind == "bool":
        if word in _TRUE:
            return True
        if word in _FALSE:
            return False
    elif spec.kind in ("int", "float"):
        number = _number(text, whole=spec.kind == "int")
        if number is not None:
            if not within_limits(number, Option(spec.label, minimum=spec.minimum, maximum=spec.maximum)):
                finite = "" if math.isfinite(number) else "a finite number "
                raise ValueError(f"{flag} must be {finite}{_limits(spec)}, got {text!r}; give a value in that range "
                                 f"(or leave {flag} out for the default)")
            return number
    raise ValueError(f"{flag}: cannot use {text!r}; expected {_expected(spec)}")


def _number(text: str, *, whole: bool) -> float | int | None:
    """The number in `text` (None if there is none, or it is not whole where that is needed)."""
    try:
        number = float(text)
    except ValueError:
        return None
    if whole:
        return int(number) if number.is_integer() else None
    return number


def _limits(spec: OptionSpec) -> str:
    unit = f" {spec.unit}" if spec.unit else ""
    if spec.minimum is not None and spec.maximum is not None:
        return f"between {spec.minimum:g} and {spec.maximum:g}{unit}"
    if spec.minimum is not None:
        return f">= {spec.minimum:g}{unit}"
    return f"<= {spec.maximum:g}{unit}"


def _expected(spec: OptionSpec) -> str:
    words = []
    if spec.kind == "bool":
        words.append("true/false")
    elif spec.kind == "int":
        words.append("a whole number")
    elif spec.kind == "float":
        words.append("a number")
    words.extend(repr(c) for c in spec.choices)
    if spec.optional:
        words.append("'auto' (from the data)")
    return " or ".join(words) or spec.annotation
