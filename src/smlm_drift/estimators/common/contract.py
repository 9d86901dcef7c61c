"""The public boundary of every estimator: options checked against their contract (the limits in their
``Annotated`` type hints) before any work, and the old names of renamed options accepted for one release."""

from __future__ import annotations

import functools
import math
import typing
import warnings
from collections.abc import Callable
from numbers import Real
from typing import Any, TypeVar

from smlm_drift.estimators.common.option import describe_hint, within_limits
from smlm_drift.extent import check_frame_span
from smlm_drift.table import LocalizationTable

__all__ = ["options_contract", "option_renames", "check_limits"]

F = TypeVar("F", bound=Callable[..., Any])


def options_contract(**old_to_new: str) -> Callable[[F], F]:
    """Decorate an estimator: numbers outside an option's limits raise ``ValueError`` naming the option, the
    value and the limits (:func:`check_limits`), a frame range too long for per-frame arrays is refused
    (:func:`smlm_drift.extent.check_frame_span`), and each old keyword name in `old_to_new` is accepted for
    its new name, with a ``DeprecationWarning`` (both names at once raise ``ValueError``).

    The wrapper keeps the estimator's signature and type hints (``functools.wraps``), so option lists
    (command line, widgets) show only the new names; the map travels as ``renamed_options``.
    """

    def decorate(func: F) -> F:
        @functools.wraps(func)
        def estimator(locs: Any, /, **options: Any) -> Any:
            for old, new in old_to_new.items():
                if old in options:
                    if new in options:
                        raise ValueError(f"{old} and {new} are the same option (the first is its old name); "
                                         f"pass only {new}")
                    warnings.warn(f"option {old} is deprecated and will be removed; use {new}", DeprecationWarning,
                                  stacklevel=2)
                    options[new] = options.pop(old)
            check_limits(func, options)
            if isinstance(locs, LocalizationTable) and len(locs):
                check_frame_span(locs.first_frame, locs.last_frame)
            return func(locs, **options)

        estimator.renamed_options = dict(old_to_new)  # type: ignore[attr-defined]
        return estimator  # type: ignore[return-value]

    return decorate


def check_limits(func: Callable[..., Any], options: dict[str, Any]) -> None:
    """``ValueError`` for the first number in `options` outside the limits its type hint declares."""
    hints = typing.get_type_hints(func, include_extras=True)
    for name, value in options.items():
        if name not in hints or isinstance(value, bool) or not isinstance(value, Real):
            continue
        option = describe_hint(hints[name]).option
        if option is None or within_limits(float(value), option):
            continue
        unit = f" {option.unit}" if option.unit else ""
        bounds = [f">= {option.minimum:g}{unit}" if option.minimum is not None else "",
                  f"<= {option.maximum:g}{unit}" if option.maximum is not None else ""]
        finite = "" if math.isfinite(value) else "a finite number "
        raise ValueError(f"{name} must be {finite}{' and '.join(b for b in bounds if b)}, got {value}")


def option_renames(func: Callable[..., Any]) -> dict[str, str]:
    """Old option name -> new name of an estimator decorated with :func:`options_contract` (else empty)."""
    return dict(getattr(func, "renamed_options", {}))
