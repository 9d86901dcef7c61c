"""Data-derived defaults and option validation."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable
from smlm_drift.estimators.common.defaults import (
    FALLBACK_UNCERTAINTY_NM,
    default_render_pixel_nm,
    median_uncertainty_nm,
    validate_choice,
    validate_count,
    validate_positive,
)


def _table(extent_nm: float, uncertainty_nm: float | None) -> LocalizationTable:
    x = np.array([0.0, extent_nm, 10.0])
    u = None if uncertainty_nm is None else np.array([uncertainty_nm, uncertainty_nm, np.nan])
    return LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=x, y_nm=np.zeros(3), uncertainty_nm=u)


def test_render_pixel_follows_the_precision_until_the_field_is_too_large():
    assert median_uncertainty_nm(_table(1000.0, 7.0)) == 7.0  # the NaN is ignored
    assert median_uncertainty_nm(_table(1000.0, None)) == FALLBACK_UNCERTAINTY_NM
    assert default_render_pixel_nm(_table(1000.0, 7.0)) == 14.0  # 2 sigma
    assert default_render_pixel_nm(_table(384_000.0, 7.0)) == 1000.0  # 384 px across the field
    # the display render's settings: one sigma, 2 to 50 nm, at most 4096 px
    assert default_render_pixel_nm(_table(1000.0, 0.5), sigmas=1.0, min_nm=2.0, max_nm=50.0, max_side_px=4096) == 2.0
    assert default_render_pixel_nm(_table(1000.0, 80.0), sigmas=1.0, min_nm=2.0, max_nm=50.0, max_side_px=4096) == 50.0


@pytest.mark.parametrize("value", [0, -1.0, np.nan, np.inf, None, True])
def test_validate_positive_names_the_option(value):
    with pytest.raises(ValueError, match="link_radius_nm must be > 0"):
        validate_positive(link_radius_nm=value)


@pytest.mark.parametrize("value", [0, 2.5, -3, np.inf])
def test_validate_count_names_the_option(value):
    with pytest.raises(ValueError, match="max_iter must be a whole number >= 1"):
        validate_count(max_iter=value)


def test_validate_choice_lists_the_choices():
    validate_choice("density", "auto", ("auto", "isotropic"))
    with pytest.raises(ValueError, match="density must be 'auto' or 'isotropic', got 'sharp'"):
        validate_choice("density", "sharp", ("auto", "isotropic"))
    with pytest.raises(ValueError, match="got \\['auto'\\]"):
        validate_choice("density", ["auto"], ("auto", "isotropic"))


def test_thread_pools_follow_an_explicit_limit(monkeypatch):
    from smlm_drift.estimators.common.threads import MAX_THREADS, worker_threads

    monkeypatch.delenv("SMLM_DRIFT_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # what batch workers set
    assert worker_threads() == 1
    monkeypatch.setenv("SMLM_DRIFT_THREADS", "3")
    assert worker_threads() == 3
    monkeypatch.delenv("SMLM_DRIFT_THREADS")
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert 1 <= worker_threads() <= MAX_THREADS
