"""Item 1: options are typed controls built from the estimators' type hints, with auto toggles that show the
value used; methods in words; a line saying why auto chose what it chose."""

import numpy as np
import pytest
from magicgui.widgets import CheckBox, ComboBox, FloatSpinBox
from widget_harness import drift_widget, open_file, run_estimate, shown

from smlm_drift.estimators import METHODS, estimate_drift, method_options
from smlm_drift.estimators.auto import resolve_auto
from smlm_drift._widgets.option_controls import SHOWN_ELSEWHERE, OptionsPanel


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_option_is_a_typed_control_with_the_estimators_contract(method, qtbot):
    panel = OptionsPanel(method)
    qtbot.addWidget(panel.native)
    specs = {s.name: s for s in method_options(method) if s.kind != "other" and s.name not in SHOWN_ELSEWHERE}
    assert set(panel.controls) == set(specs)
    for name, control in panel.controls.items():
        spec = specs[name]
        assert "_" not in control.row.label and control.row.label == spec.label  # words, not identifiers
        assert spec.description[:30] in control.control.tooltip  # the numpydoc text
        if spec.kind in ("int", "float"):
            assert isinstance(control.control, FloatSpinBox)
            native = control.control.native
            assert native.suffix() == (f" {spec.unit}" if spec.unit else "")
            assert native.minimum() == pytest.approx(spec.minimum if spec.minimum is not None else 0.0)
            if spec.maximum is not None:
                assert native.maximum() == pytest.approx(spec.maximum)
            assert native.decimals() == 0 if spec.kind == "int" else native.decimals() >= 2
        elif spec.kind == "bool":
            assert isinstance(control.control, CheckBox) and control.control.value == spec.default
        else:
            assert isinstance(control.control, ComboBox)
            assert [v for v in control.control.choices] == list(spec.choices)
        assert (control.auto is not None) == (spec.kind in ("int", "float") and (spec.optional or "auto" in spec.choices))


def test_auto_toggle_greys_the_control_and_values_follow_the_controls(qtbot):
    panel = OptionsPanel("rcc")
    qtbot.addWidget(panel.native)
    segment = panel.controls["segment_frames"]
    assert segment.is_auto and not segment.control.enabled
    assert segment.control.native.text().strip() == "auto (frames)"  # not a number before a run; its unit
    assert panel.controls["max_drift_nm"].control.native.text().strip() == "auto (nm)"
    assert "segment_frames" not in panel.values()
    segment.auto.value = False
    assert segment.control.enabled
    segment.control.value = 250
    panel.controls["interpolation"].control.value = "linear"
    assert panel.values()["segment_frames"] == 250 and isinstance(panel.values()["segment_frames"], int)
    assert panel.values()["interpolation"] == "linear"
    segment.control.native.setValue(-7.0)  # what a user types is held to the estimator's limits
    assert panel.values()["segment_frames"] == 1


def test_estimate_uses_the_controls_and_shows_the_values_auto_used(make_napari_viewer, qtbot, sim_file, small_sim):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    widget.method.value = "rcc"
    widget.set_option("segment_frames", 200)  # set a spin box
    widget.panel.controls["interpolation"].control.value = "linear"
    correction = run_estimate(qtbot, widget)
    expected = estimate_drift(widget.dataset.current().table(), method="rcc", segment_frames=200,
                              interpolation="linear")
    np.testing.assert_allclose(correction.result.drift_nm, expected.drift_nm)
    # the options left on auto now show what the estimator derived, greyed
    pixel = widget.panel.controls["render_pixel_nm"]
    assert pixel.is_auto and not pixel.control.enabled
    assert pixel.control.value == pytest.approx(correction.result.parameters["render_pixel_nm"], abs=0.01)
    assert pixel.control.native.text().endswith(" nm")
    # unticking auto starts from the value used
    pixel.auto.value = False
    assert widget.panel.values()["render_pixel_nm"] == pytest.approx(correction.result.parameters["render_pixel_nm"],
                                                                       abs=0.01)


def test_methods_are_listed_in_words_with_their_short_names(make_napari_viewer, qtbot):
    widget = drift_widget(make_napari_viewer(), qtbot)
    combo = widget.method.native
    labels = {combo.itemData(i): combo.itemText(i) for i in range(combo.count())}
    assert set(labels) == {"auto", *METHODS}
    assert labels["rcc"] == "Cross-correlation (RCC)"
    assert labels["smss-bayes"] == "Bayesian shift smoother (SMSS-Bayes)"
    assert labels["plss-tracks"] == "Tracks / fiducials (PLSS tracks)"
    assert all("(" in text for text in labels.values())


def test_auto_says_why_it_chose_its_method(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    assert widget.method.value == "auto" and shown(widget.auto_reason)
    assert "stay on for" in widget.auto_reason.value  # the rule, before a run
    correction = run_estimate(qtbot, widget)
    chosen = resolve_auto(widget.dataset.current().table())
    assert correction.result.parameters["auto"] == chosen
    assert widget.auto_reason.value.startswith("Auto chose")  # the line under the method says why
    assert "mean on-time" in widget.auto_reason.value and "Auto chose" not in widget.status.value  # once
    widget.method.value = "plss-tracks"
    assert not shown(widget.auto_reason) and "max_gap_frames" in widget.panel.controls


def test_no_option_is_a_free_text_field(make_napari_viewer, qtbot):
    from qtpy.QtWidgets import QLineEdit

    widget = drift_widget(make_napari_viewer(), qtbot)
    for method in ("auto", *METHODS):
        widget.method.value = method
        edits = [e for e in widget.options_box.native.findChildren(QLineEdit)
                 if e.parent() is not None and not hasattr(e.parent(), "setDecimals")]
        assert edits == [], method  # only the line edits inside spin boxes


def test_a_value_per_axis_is_shown_beside_the_control_with_its_unit(qtbot):
    panel = OptionsPanel("smss-bayes")
    qtbot.addWidget(panel.native)
    panel.native.show()  # a label's visibility is its window's
    step = panel.controls["step_std_nm"]
    assert step.control.native.text().strip() == "auto (nm)"
    step.show_used([4.27, 4.54])
    assert step.used.visible and step.used.value == "= 4.27, 4.54 nm"
    assert step.control.native.text().strip() == "→"  # not "auto (nm)" cut to "(nm)" in a narrow box
    step.reset_used()
    assert not step.used.visible and step.control.native.text().strip() == "auto (nm)"
