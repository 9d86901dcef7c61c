"""Options renamed to say their unit and meaning; the old names keep working for one release."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["renamed_options", "option_renames"]

F = TypeVar("F", bound=Callable[..., Any])


def renamed_options(**old_to_new: str) -> Callable[[F], F]:
    """Decorate an estimator so that each old keyword name is accepted for its new name, with a
    ``DeprecationWarning``; both names at once raise ``ValueError``.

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
            return func(locs, **options)

        estimator.renamed_options = dict(old_to_new)  # type: ignore[attr-defined]
        return estimator  # type: ignore[return-value]

    return decorate


def option_renames(func: Callable[..., Any]) -> dict[str, str]:
    """Old option name -> new name of an estimator decorated with :func:`renamed_options` (else empty)."""
    return dict(getattr(func, "renamed_options", {}))
