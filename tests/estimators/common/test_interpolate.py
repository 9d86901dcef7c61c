"""From drift at segment centres to every frame: the spline through the centres, linear ends, and the
per-frame table used when many localizations share a frame."""

import numpy as np
import pytest

from smlm_drift.estimators.common.interpolate import REPEATS_FOR_TABLE, segments_to_frames


@pytest.mark.parametrize("kind", ["cubic", "linear"])
def test_a_line_is_kept_exactly_inside_and_beyond_the_centres(kind):
    centres = np.array([10.0, 30.0, 50.0, 70.0])
    values = np.column_stack([2.0 * centres - 5.0, -0.5 * centres])
    frames = np.arange(0, 90)
    out = segments_to_frames(centres, values, frames, kind=kind)
    np.testing.assert_allclose(out, np.column_stack([2.0 * frames - 5.0, -0.5 * frames]), atol=1e-9)


@pytest.mark.parametrize("kind", ["cubic", "linear"])
def test_localization_frames_looked_up_per_frame_equal_the_pointwise_values(kind):
    """Whole frames repeated more than REPEATS_FOR_TABLE times are evaluated once each and looked up: the
    values must be those of evaluating every localization's frame (given as floats), bit for bit, also
    before the first and after the last centre."""
    rng = np.random.default_rng(2)
    centres = np.sort(rng.uniform(20, 480, 12))
    values = rng.normal(0, 30, (12, 2))
    frames = rng.integers(0, 500, 500 * (REPEATS_FOR_TABLE + 2))  # ~6 localizations per frame, unsorted
    looked_up = segments_to_frames(centres, values, frames, kind=kind)
    pointwise = segments_to_frames(centres, values, frames.astype(float), kind=kind)
    np.testing.assert_array_equal(looked_up, pointwise)
    assert looked_up.shape == (len(frames), 2)


@pytest.mark.parametrize("first", [0, 17])
def test_the_per_frame_table_is_looked_up_like_a_row_gather(first):
    rng = np.random.default_rng(4)
    centres = np.array([first + 5.0, first + 40.0, first + 90.0])
    values = rng.normal(size=(3, 2))
    frames = np.sort(rng.integers(first, first + 100, 50 * 100))
    table = segments_to_frames(centres, values, np.arange(first, first + 100, dtype=float), kind="linear")
    out = segments_to_frames(centres, values, frames, kind="linear")
    np.testing.assert_array_equal(out, table[frames - frames.min()])
