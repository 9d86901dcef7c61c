"""The estimators' public boundary: limits from the type hints, renamed options for one release."""

from typing import Annotated

import pytest

from smlm_drift.estimators.common.contract import option_renames, options_contract
from smlm_drift.estimators.common.option import Option


@options_contract(render_nm="render_pixel_nm")
def _estimator(locs, *, render_pixel_nm: Annotated[float, Option("Render pixel", unit="nm", minimum=0.5)] = 1.0):
    return locs, render_pixel_nm


def test_old_name_maps_to_the_new_one_with_a_warning():
    with pytest.warns(DeprecationWarning, match="render_nm is deprecated.*use render_pixel_nm"):
        assert _estimator("t", render_nm=5.0) == ("t", 5.0)
    assert _estimator("t", render_pixel_nm=3.0) == ("t", 3.0)
    assert option_renames(_estimator) == {"render_nm": "render_pixel_nm"}


def test_both_names_at_once_is_an_error():
    with pytest.raises(ValueError, match="pass only render_pixel_nm"):
        _estimator("t", render_nm=5.0, render_pixel_nm=3.0)


@pytest.mark.parametrize("value", [0.4, -1.0, float("nan"), float("inf")])
def test_numbers_outside_the_limits_are_refused_naming_option_value_and_limit(value):
    with pytest.raises(ValueError, match=r"render_pixel_nm must be (a finite number )?>= 0.5 nm, got"):
        _estimator("t", render_pixel_nm=value)
    assert _estimator("t", render_pixel_nm=0.5) == ("t", 0.5)
