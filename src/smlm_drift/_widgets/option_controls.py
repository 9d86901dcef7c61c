"""An estimator's options as typed controls, built from its type hints
(:func:`smlm_drift.estimators.method_options`): spin boxes with the unit as suffix and the estimator's
limits, check boxes, combo boxes of the allowed words; an *auto* toggle for every data-derived option that
greys the control and, after a run, shows the value the estimator used.  Labels in words, tooltips from
the numpydoc.  No option is a free-text field.
"""

from __future__ import annotations

import html
import math
from typing import Any

from magicgui.widgets import CheckBox, Container, Label, create_widget
from qtpy.QtCore import Qt

from smlm_drift.estimators import OptionSpec, method_options

__all__ = ["OptionControl", "OptionsPanel", "SHOWN_ELSEWHERE"]

#: Options the widgets offer as controls of their own ("Correct z" follows the data set).
SHOWN_ELSEWHERE = ("estimate_z",)
#: Upper end of a spin box whose option has no maximum.
UNBOUNDED = 1e9
#: Most decimals a float spin box shows.
MAX_DECIMALS = 4
#: Words for the values of choice options.
CHOICE_WORDS = {"auto": "Auto (from the data)", "none": "None", "rcc": "RCC first pass", "cubic": "Cubic spline",
                "linear": "Linear", "isotropic": "Isotropic", "oriented": "Oriented along the structure"}


def _decimals(spec: OptionSpec) -> int:
    smallest = min((abs(v) for v in (spec.minimum, spec.step) if v), default=1.0)
    return int(min(max(2, math.ceil(-math.log10(smallest)) if smallest < 1 else 2), MAX_DECIMALS))


def _tooltip(spec: OptionSpec) -> str:
    unit = f" ({spec.unit})" if spec.unit else ""
    return f"<p><b>{html.escape(spec.label)}</b>{unit}<br>{html.escape(spec.description)}</p>"


def _auto_text(spec: OptionSpec) -> str:
    """What an auto control shows before a run: "auto" and its unit (Qt's special value text replaces the
    suffix, so without it the unit would be hidden until a value is used)."""
    return f"auto ({spec.unit})" if spec.unit else "auto"


def _is_auto(spec: OptionSpec) -> bool:
    """Data-derived: None allowed, or a number next to the word "auto" (``rmax_nm``)."""
    return spec.kind in ("int", "float") and (spec.optional or "auto" in spec.choices)


class OptionControl:
    """The control of one option (and its auto toggle and "used" note), in a horizontal row."""

    def __init__(self, spec: OptionSpec) -> None:
        self.spec = spec
        self.auto: CheckBox | None = None
        self.used = Label(value="", visible=False)  # a used value the spin box cannot show (one per axis)
        self.last_used: Any = None
        tooltip = _tooltip(spec)
        if spec.kind in ("int", "float"):
            # ints too get a FloatSpinBox with 0 decimals: magicgui's SpinBox (QLargeIntSpinBox) has no suffix
            self.control = create_widget(annotation=float, widget_type="FloatSpinBox", label=spec.label, options={
                "min": float(spec.minimum if spec.minimum is not None else 0.0),
                "max": float(spec.maximum if spec.maximum is not None else UNBOUNDED),
                "step": float(spec.step or 1.0), "tooltip": tooltip})
            native = self.control.native
            native.setDecimals(0 if spec.kind == "int" else _decimals(spec))
            native.setMinimum(float(spec.minimum if spec.minimum is not None else 0.0))
            if spec.unit:
                native.setSuffix(f" {spec.unit}")
            default = spec.default
            if isinstance(default, int | float) and not isinstance(default, bool):
                self.control.value = float(default)
            if _is_auto(spec):
                self.auto = CheckBox(value=True, text="auto", tooltip="Derive this option from the data")
                self.auto.changed.connect(self._auto_changed)
        elif spec.kind == "bool":
            self.control = create_widget(value=bool(spec.default), annotation=bool, label=spec.label,
                                         options={"tooltip": tooltip})
            self.control.text = ""  # the row's label says it
        elif spec.kind == "choice":
            choices = [(CHOICE_WORDS.get(str(c), str(c).capitalize()), c) for c in spec.choices]
            self.control = create_widget(value=spec.default, annotation=str, widget_type="ComboBox",
                                         label=spec.label, options={"choices": choices, "tooltip": tooltip})
        else:
            raise ValueError(f"option {spec.name} of kind {spec.kind!r} has no control; it is set from Python only")
        parts = [self.control] + ([self.auto] if self.auto is not None else []) + [self.used]
        self.row = Container(widgets=parts, layout="horizontal", labels=False, label=spec.label, tooltip=tooltip)
        self.row.margins = (0, 0, 0, 0)
        for part in parts[1:]:
            # centred, so the auto box and the note (shorter than a spin box) do not cap the row's height: a
            # row takes the least of its parts' largest heights, and the spin box was squeezed to the box's
            self.row.native.layout().setAlignment(part.native, Qt.AlignmentFlag.AlignVCenter)
        self._auto_changed()

    # ------------------------------------------------------------------ state
    @property
    def is_auto(self) -> bool:
        return self.auto is not None and bool(self.auto.value)

    def _auto_changed(self, *_: Any) -> None:
        self.control.enabled = not self.is_auto
        if self.auto is not None:
            waiting = self.is_auto and self.last_used is None
            self.control.native.setSpecialValueText(_auto_text(self.spec) if waiting else "")
            if waiting:
                self.control.value = self.control.min  # shown as "auto" (Qt's special value text)

    def value(self) -> Any:
        """The value to pass to the estimator (not used when the control is on auto)."""
        v = self.control.value
        if self.spec.kind == "int":
            return int(round(v))
        if self.spec.kind == "float":
            return float(v)
        return v

    def set_value(self, value: Any) -> None:
        """Set the option as a user would: untick auto, enter the value."""
        if self.auto is not None:
            self.auto.value = False
        self.control.value = value

    def show_used(self, used: Any) -> None:
        """After a run: show the value the estimator used (in the greyed control when on auto)."""
        self.last_used = used
        self.control.tooltip = f"{_tooltip(self.spec)}<p>Used in the last run: {html.escape(str(used))}</p>"
        if not self.is_auto:
            self.used.value, self.used.visible = "", False
            return
        scalar = isinstance(used, int | float) and not isinstance(used, bool) and math.isfinite(used)
        if scalar and self.control.min <= used <= self.control.max:
            self.used.value, self.used.visible = "", False
            self.control.native.setSpecialValueText("")
            self.control.value = float(used)
        elif isinstance(used, list | tuple) and used:
            unit = f" {self.spec.unit}" if self.spec.unit else ""
            self.used.value = "= " + ", ".join(f"{float(v):.3g}" for v in used) + unit
            self.used.visible = True
            # the values, one per axis with their unit, are beside it (the box is too narrow for "auto (nm)")
            self.control.native.setSpecialValueText("→")

    def reset_used(self) -> None:
        """Forget the values of the last run (another data set or method): auto shows "auto" again."""
        self.used.value, self.used.visible = "", False
        self.last_used = None
        self.control.tooltip = _tooltip(self.spec)
        self._auto_changed()


class OptionsPanel(Container):
    """Controls for every option of `method` a user can set (arrays and results are passed from Python only).

    Its ``changed`` signal fires on any change of a control or an auto toggle.
    """

    def __init__(self, method: str, *, skip: tuple[str, ...] = SHOWN_ELSEWHERE) -> None:
        self.method = method
        self.controls: dict[str, OptionControl] = {}
        if method != "auto":
            for spec in method_options(method):
                if spec.kind != "other" and spec.name not in skip:
                    self.controls[spec.name] = OptionControl(spec)
        super().__init__(widgets=[c.row for c in self.controls.values()], labels=True)
        self.margins = (0, 0, 0, 0)

    def values(self) -> dict[str, Any]:
        """Options to pass: every control not on auto."""
        return {name: c.value() for name, c in self.controls.items() if not c.is_auto}

    def set_option(self, name: str, value: Any) -> None:
        self.controls[name].set_value(value)

    def show_used(self, parameters: dict[str, Any]) -> None:
        for name, control in self.controls.items():
            if name in parameters:
                control.show_used(parameters[name])

    def reset_used(self) -> None:
        for control in self.controls.values():
            control.reset_used()
