"""Renamed options: the old name works for one release, with a DeprecationWarning."""

import pytest

from smlm_drift.estimators.common.renames import option_renames, renamed_options


@renamed_options(render_nm="render_pixel_nm")
def _estimator(locs, *, render_pixel_nm: float = 1.0):
    return locs, render_pixel_nm


def test_old_name_maps_to_the_new_one_with_a_warning():
    with pytest.warns(DeprecationWarning, match="render_nm is deprecated.*use render_pixel_nm"):
        assert _estimator("t", render_nm=5.0) == ("t", 5.0)
    assert _estimator("t", render_pixel_nm=3.0) == ("t", 3.0)
    assert option_renames(_estimator) == {"render_nm": "render_pixel_nm"}


def test_both_names_at_once_is_an_error():
    with pytest.raises(ValueError, match="pass only render_pixel_nm"):
        _estimator("t", render_nm=5.0, render_pixel_nm=3.0)
