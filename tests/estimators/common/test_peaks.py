"""The one sub-pixel peak: exact for parabolas and sampled Gaussians, zero where there is no maximum."""

import numpy as np

from smlm_drift.estimators.common.peaks import gaussian_vertex, parabola_vertex

#: Sub-sample offsets are recovered to this (samples) where the model is exact.
TOL_OFFSET = 1e-9


def test_parabola_vertex_is_exact_for_a_parabola():
    for true in (-0.4, 0.0, 0.27):
        values = [-(x - true) ** 2 * 3.0 + 7.0 for x in (-1, 0, 1)]
        offset, curvature = parabola_vertex(*values)
        assert abs(float(offset) - true) < TOL_OFFSET
        assert abs(float(curvature) + 6.0) < TOL_OFFSET


def test_no_maximum_gives_zero_offset_and_offsets_are_bounded():
    offset, curvature = parabola_vertex(np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([1.0, 0.999]))
    assert offset[0] == 0.0 and curvature[0] > 0  # a minimum
    assert 0 < offset[1] <= 0.5  # a maximum leaning right, within half a sample


def test_gaussian_vertex_is_exact_for_a_sampled_gaussian():
    true, width = 0.31, 1.7
    samples = np.exp(-0.5 * ((np.array([-1.0, 0.0, 1.0]) - true) / width) ** 2)
    assert abs(float(gaussian_vertex(*samples)) - true) < TOL_OFFSET
    # with a non-positive neighbour the plain parabola is used (still a maximum to the right)
    assert 0 < float(gaussian_vertex(-0.1, 1.0, 0.8)) <= 0.5
