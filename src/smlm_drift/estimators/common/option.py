"""The contract of an estimator option, in its type hint: ``Annotated[int | None, Option("Segment length",
unit="frames", minimum=1)]``.

One source for every front end: the command line reads the type to parse text, the napari widgets build
a spin box with the unit as suffix and the limits, a check box or a combo box, with the label in words
and the numpydoc description as tooltip (:class:`~smlm_drift.estimators.registry.OptionSpec`).
"""

from __future__ import annotations

import re
import types
import typing
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

__all__ = ["Option", "OptionType", "describe_hint", "numpydoc_parameters"]


@dataclass(frozen=True)
class Option:
    """What a front end needs to know about an option beyond its type.

    Attributes
    ----------
    label : str
        The option in words ("Segment length"), for labels.
    unit : str
        ``"nm"``, ``"frames"``, ``"segments"`` or ``""``: the suffix of a spin box, part of the label.
    minimum, maximum : float or None
        Limits the estimator accepts (inclusive); the estimator's validation raises outside them.
    step : float or None
        A sensible increment for a spin box.
    """

    label: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    step: float | None = None


@dataclass(frozen=True)
class OptionType:
    """The type of an option, resolved from its hint.

    ``kind`` is ``"int"``, ``"float"``, ``"bool"``, ``"choice"`` (a ``Literal``) or ``"other"`` (arrays,
    results: not settable from text); ``choices`` the ``Literal`` values (also those allowed next to a
    number, such as ``"auto"`` for ``float | Literal["auto"]``); ``optional`` whether None is allowed
    (None means: derive the value from the data); ``option`` the :class:`Option` metadata, if any.
    """

    kind: Literal["int", "float", "bool", "choice", "other"]
    choices: tuple[Any, ...] = ()
    optional: bool = False
    option: Option | None = None


def _members(hint: Any) -> list[Any]:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(hint) for m in _members(arg)]
    return [hint]


def describe_hint(hint: Any) -> OptionType:
    """Resolve an option's type hint (``typing.get_type_hints(..., include_extras=True)``)."""
    option = None
    if typing.get_origin(hint) is typing.Annotated:
        hint, *extras = typing.get_args(hint)
        option = next((e for e in extras if isinstance(e, Option)), None)
    members = _members(hint)
    optional = type(None) in members
    members = [m for m in members if m is not type(None)]
    choices = tuple(v for m in members if typing.get_origin(m) is Literal for v in typing.get_args(m))
    plain = [m for m in members if typing.get_origin(m) is not Literal]
    if plain == [bool]:
        kind = "bool"
    elif plain == [int]:
        kind = "int"
    elif plain and all(m in (int, float) for m in plain):
        kind = "float"
    elif choices and not any(m in (int, float, bool) for m in plain):
        kind = "choice"  # words; other members (a DriftResult) can only be passed from Python
    else:
        kind = "other"
    return OptionType(kind=kind, choices=choices, optional=optional, option=option)


def numpydoc_parameters(doc: str | None) -> dict[str, str]:
    """Name -> description (one paragraph, whitespace collapsed) from a numpydoc Parameters section."""
    if not doc:
        return {}
    lines = doc.expandtabs().splitlines()
    out: dict[str, str] = {}
    inside = False
    name = None
    indent = None
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped == "Parameters" and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            inside = True
            continue
        if not inside or set(stripped) == {"-"}:
            continue
        if stripped and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"} and stripped != "Parameters":
            break  # the next section
        here = len(line) - len(line.lstrip())
        if stripped and (indent is None or here <= indent) and not stripped.startswith(("-", "*")):
            indent = here
            name = re.split(r"\s*:", stripped, maxsplit=1)[0].strip()
            out[name] = ""
        elif name is not None and stripped:
            out[name] = (out[name] + " " + stripped).strip()
    return out


def within_limits(value: float, option: Option | None) -> bool:
    """Whether a number respects the option's limits (no limits: any finite number)."""
    if option is None:
        return bool(np.isfinite(value))
    return bool(np.isfinite(value) and (option.minimum is None or value >= option.minimum)
                and (option.maximum is None or value <= option.maximum))
