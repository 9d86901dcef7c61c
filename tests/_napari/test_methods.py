"""Method labels in words and auto's reason, consistent with what auto runs."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable
from smlm_drift._napari.methods import METHOD_LABELS, auto_choice, method_choices, method_short
from smlm_drift.estimators import METHODS
from smlm_drift.estimators.auto import resolve_auto
from smlm_drift.simulate import simulate


def test_every_method_has_a_label_in_words_with_its_short_name():
    assert set(METHOD_LABELS) == {"auto", *METHODS}
    for method in METHODS:
        label = METHOD_LABELS[method]
        assert label.endswith(f"({method_short(method)})") and "_" not in label
    assert [m for _, m in method_choices(["rcc", "auto", "plss"])] == ["auto", "rcc", "plss"]


@pytest.mark.parametrize("on_time, expected", [(1.5, "smss-bayes"), (8.0, "plss-tracks")])
def test_auto_reason_matches_the_rule(on_time, expected):
    sim = simulate(n_frames=300, locs_per_frame=8, on_time_frames=on_time, drift="smooth", n_filaments=4,
                   field_nm=4000, rng=3)
    method, why = auto_choice(sim.locs)
    assert method == resolve_auto(sim.locs) == expected
    assert why.startswith(f"Auto chose {METHOD_LABELS[expected]}") and "mean on-time" in why


def test_auto_reason_for_one_frame():
    locs = LocalizationTable.from_arrays(frame=np.zeros(5, int), x_nm=np.arange(5.0), y_nm=np.arange(5.0))
    method, why = auto_choice(locs)
    assert method == "rcc" and why.startswith("Auto chose Cross-correlation (RCC)") and "one frame" in why


def test_engine_messages_read_in_the_widgets_words():
    """A warning names the fix by option name; the widget shows the control's label with it, and the method
    by the short name of its list."""
    from smlm_drift._napari.methods import in_widget_terms

    text = in_widget_terms("plss-tracks: first pass (rcc): use longer segments (segment_frames) or a larger "
                           "max_drift_nm")
    assert text == ("PLSS tracks: first pass (rcc): use longer segments ('Segment length', segment_frames) or a "
                    "larger 'Search window (±)' (max_drift_nm)")
    assert in_widget_terms("nothing to translate here: window, radius") == "nothing to translate here: window, radius"
    # the split-half error is the drift widget's checkbox there, not an argument or a flag
    assert in_widget_terms("check it with its split-half error (quality=True / --report)") == \
        "check it with its split-half error ('Estimate the error')"
