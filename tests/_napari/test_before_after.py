"""Before / after views on a viewer model."""

import math

import numpy as np
import pytest
from napari.components import ViewerModel

from smlm_drift._napari.before_after import FRC_WORSE_FRACTION, BeforeAfter, frc_text, frc_warning
from smlm_drift._napari.correction import FrcResolution


def _viewer():
    viewer = ViewerModel()
    before = [viewer.add_image(np.zeros((4, 4)), name="a render"), viewer.add_points(np.zeros((2, 2)), name="a")]
    after = [viewer.add_image(np.zeros((4, 4)), name="a corrected render"),
             viewer.add_points(np.zeros((2, 2)), name="a corrected")]
    other = viewer.add_points(np.ones((1, 2)), name="notes")
    return viewer, before, after, other


def test_views_show_what_they_say_and_side_by_side_restores():
    viewer, before, after, other = _viewer()
    views = BeforeAfter(viewer)
    views.show("after", before=before, after=after)
    assert [l.visible for l in before + after] == [False, False, True, True]
    views.show("before", before=before, after=after)
    assert [l.visible for l in before + after] == [True, True, False, False]
    views.show("side by side", before=before, after=after, text=frc_text(FrcResolution(50.0, 10.0), FrcResolution(40.0, 10.0)))
    assert viewer.canvas.grid.enabled and [l.name for l in viewer.layers if l.visible] == ["a render",
                                                                                          "a corrected render"]
    assert "before 50.0 nm, after 40.0 nm" in viewer.canvas.overlays.text.text
    views.show("after", before=before, after=after)
    assert not viewer.canvas.grid.enabled and other.visible
    with pytest.raises(ValueError, match="view must be one of"):
        views.show("overlay", before=before, after=after)


def test_points_hidden_by_default_are_not_shown_by_a_view_unless_the_user_showed_them():
    from smlm_drift._napari.layers import HIDDEN_POINTS_KEY

    viewer, before, after, _ = _viewer()
    for layer in (before[1], after[1]):  # too many points to see the render through: hidden at opening
        layer.metadata[HIDDEN_POINTS_KEY] = True
        layer.visible = False
    views = BeforeAfter(viewer)
    views.show("before", before=before, after=after)
    assert [l.visible for l in before + after] == [True, False, False, False]
    views.show("after", before=before, after=after)
    assert [l.visible for l in before + after] == [False, False, True, False]
    after[1].visible = True  # the user ticks their eye: kept while their view is shown
    views.show("after", before=before, after=after)
    assert after[1].visible


def test_frc_text_words():
    assert frc_text(None, None) == "FRC resolution: before …, after …"
    assert frc_text(FrcResolution(math.nan, 10.0), FrcResolution(41.26, 10.0)) == (
        "FRC resolution: before not measurable, after 41.3 nm\n"
        "Not measurable: the FRC curve never drops below 1/7 down to 10 nm (too few or too sparse localizations, "
        "such as beads or fiducials, or finer than the FRC renders resolve).")


def _frc(nm, finest_nm=10.0):
    return FrcResolution(nm, finest_nm)


def test_a_worse_frc_after_the_correction_is_a_warning():
    warning = frc_warning(_frc(868.0), _frc(1258.5))
    assert warning.startswith("Warning: the correction made the FRC resolution worse")
    assert "probably not reliable" in warning and "another method" in warning


@pytest.mark.parametrize(("before", "after"), [
    (_frc(52.7), _frc(41.3)),  # better
    (_frc(100.0), _frc(100.0 * (1 + FRC_WORSE_FRACTION) - 0.1)),  # within the FRC's own scatter
    (_frc(52.7), _frc(math.nan)),  # after: sharper than the renders resolve
    (_frc(math.nan, math.nan), _frc(50.0, math.nan)),  # not computed (too few localizations)
    (None, _frc(50.0)), (_frc(50.0), None),  # still being computed
])
def test_no_warning_when_the_frc_did_not_get_worse(before, after):
    assert frc_warning(before, after) == ""


def test_sharper_than_resolved_before_and_a_resolution_after_is_worse():
    assert "worse" in frc_warning(_frc(math.nan), _frc(60.0))


def test_side_by_side_text_of_an_unmeasurable_frc_is_plain_and_fits():
    """The bead sample's FRC (the curve never below 1/7): said in plain words, in lines short enough for the
    canvas (one line of both was cut off at its right edge)."""
    from smlm_drift._napari.before_after import OVERLAY_COLUMNS

    viewer, before, after, _ = _viewer()
    beads = FrcResolution(math.nan, 30.0)
    BeforeAfter(viewer).show("side by side", before=before, after=after, text=frc_text(beads, beads))
    text = viewer.canvas.overlays.text.text
    assert "not defined" not in text and "before not measurable, after not measurable" in text
    assert "too few or too sparse localizations" in " ".join(text.split())
    assert max(len(line) for line in text.splitlines()) <= OVERLAY_COLUMNS
