"""The structure-following reference density: directions, the oriented smoothing, leave-event-out emissions."""

import numpy as np
import pytest
from scipy import signal
from scipy.ndimage import map_coordinates

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.smss.oriented_density import (
    ACROSS_FRACTION,
    LINE_COHERENCE,
    ORIENTATIONS,
    line_coherence,
    oriented_density,
    oriented_kernels,
    structure_tensor_field,
)
from smlm_drift.simulate import simulate

#: Direction of a straight line read from the structure tensor to this (degrees): half the kernel spacing.
TOL_ANGLE_DEG = 180 / ORIENTATIONS / 2
#: Relative error of the FFT smoothing against a direct convolution with the sampled kernel.
TOL_RELATIVE = 1e-3
#: Leave-event-out emissions agree with a brute-force density without the event to this (nats per bin).
TOL_LOGLIK = 0.05
#: Random-walk drift (4 nm/frame) on filaments recovered with the oriented density to this (nm).
TOL_RANDOM_WALK_NM = 6.0


def _line_histogram(angle_deg, shape=(200, 200)):
    """Unit counts every 0.25 px along a line through the centre."""
    hist = np.zeros(shape)
    t = np.arange(-70, 70, 0.25)
    a = np.deg2rad(angle_deg)
    x = np.round(shape[1] / 2 + t * np.cos(a)).astype(int)
    y = np.round(shape[0] / 2 + t * np.sin(a)).astype(int)
    np.add.at(hist, (y, x), 1.0)
    return hist


def test_structure_tensor_reads_a_line_direction():
    hist = _line_histogram(30.0)
    direction, coherence = structure_tensor_field(hist, scale_px=1.5)
    on_line = hist > 0
    got = np.rad2deg(np.median(direction[on_line]))
    assert abs(got - 30.0) < TOL_ANGLE_DEG
    assert np.median(coherence[on_line]) > 0.8


def test_scattered_points_are_not_line_like():
    rng = np.random.default_rng(0)
    hist = np.zeros((300, 300))
    iy, ix = rng.integers(0, 300, (2, 3000))
    np.add.at(hist, (iy, ix), 1.0)
    line = _line_histogram(30.0, shape=(300, 300))
    scattered = line_coherence(hist, (iy, ix), smooth_px=1.5)
    on_line = np.nonzero(line)
    assert scattered < LINE_COHERENCE <= line_coherence(line, on_line, smooth_px=1.5)


def test_line_density_is_sharp_across_and_smooth_along():
    hist = _line_histogram(30.0)
    smooth_px = 2.0
    kernels = oriented_kernels(hist, smooth_px=smooth_px)
    theta = oriented_density(hist, kernels)
    # profile across the line at its centre: the along-kernel averages the counts, so the profile is the
    # across kernel (std ACROSS_FRACTION x smoothing) blurred by the line's 1-px rasterisation
    a = np.deg2rad(30.0)
    s = np.arange(-8, 8.01, 0.25)
    ys, xs = 100 + s * np.cos(a), 100 - s * np.sin(a)
    profile = map_coordinates(theta, [ys, xs], order=1)
    std = np.sqrt(np.sum(profile * s**2) / np.sum(profile))
    expected = np.sqrt((ACROSS_FRACTION * smooth_px) ** 2 + 1 / 12 + 1 / 12)
    assert std == pytest.approx(expected, rel=0.15)
    assert std < 0.85 * np.sqrt(smooth_px**2 + 1 / 6)  # the isotropic density's profile is wider
    # along the line, away from its ends, the density is flat to a few per cent
    t = np.arange(-40, 40, 1.0)
    along = map_coordinates(theta, [100 + t * np.sin(a), 100 + t * np.cos(a)], order=1)
    assert along.std() / along.mean() < 0.05


def test_oriented_density_matches_a_direct_convolution():
    rng = np.random.default_rng(1)
    hist = _line_histogram(60.0) + (rng.random((200, 200)) < 0.01)
    kernels = oriented_kernels(hist, smooth_px=1.5)
    theta = oriented_density(hist, kernels)
    m = np.arange(-25, 26)
    y, x = np.meshgrid(m, m, indexing="ij")
    for k in np.unique(kernels.index):
        u = x * kernels.cos[k] + y * kernels.sin[k]
        v = -x * kernels.sin[k] + y * kernels.cos[k]
        va, vc = kernels.var_along_px[k], kernels.var_across_px[k]
        g = np.exp(-0.5 * (u**2 / va + v**2 / vc)) / (2 * np.pi * np.sqrt(va * vc))
        direct = signal.fftconvolve(hist, g, mode="same")
        here = kernels.index == k
        assert np.max(np.abs(direct[here] - theta[here])) < TOL_RELATIVE * theta.max()


def test_transforms_and_pixel_groups_kept_between_calls_give_a_fresh_calls_density():
    rng = np.random.default_rng(2)
    first = _line_histogram(60.0) + (rng.random((200, 200)) < 0.01)
    second = _line_histogram(150.0) + (rng.random((200, 200)) < 0.01)
    kept: dict = {}
    for hist in (first, second, first):  # other kernels in the same dict: their own grouping, not the last one's
        kernels = oriented_kernels(hist, smooth_px=1.5)
        assert np.array_equal(oriented_density(hist, kernels, transfers=kept), oriented_density(hist, kernels))
        assert np.array_equal(oriented_density(hist * 2.0, kernels, transfers=kept),
                              oriented_density(hist * 2.0, kernels))


def test_oriented_leave_event_out_matches_a_density_without_the_event(leave_event_out_gap):
    def oriented(full_hist):
        kernels = oriented_kernels(full_hist, smooth_px=10.0 / 6.7)
        assert (kernels.index < ORIENTATIONS).mean() > 0.05  # the filaments got oriented kernels
        return (lambda hist: oriented_density(hist, kernels)), kernels

    assert leave_event_out_gap(oriented) < TOL_LOGLIK


def test_smss_bayes_orients_on_filaments_and_not_on_clusters():
    filaments = simulate(n_frames=2000, locs_per_frame=10, drift="random_walk", drift_step_nm=4.0, n_filaments=10,
                         field_nm=5000, rng=6)
    clusters = simulate(structure="clusters", n_clusters=60, sites_per_cluster=12, cluster_radius_nm=40.0,
                        field_nm=5000, n_frames=1500, locs_per_frame=20, on_time_frames=5.0, sigma_nm=6.0,
                        drift="smooth", drift_max_nm=100.0, rng=7)
    on_filaments = estimate_drift(filaments.locs, method="smss-bayes")
    on_clusters = estimate_drift(clusters.locs, method="smss-bayes", max_iter=2)
    # the first iteration's histogram (pre-estimate corrected) may be too blurred to look line-like
    assert set(on_filaments.diagnostics.density_used[1:]) == {"oriented"}
    assert set(on_clusters.diagnostics.density_used) == {"isotropic"}
    assert drift_rmse_nm(on_filaments, filaments.truth.drift) < TOL_RANDOM_WALK_NM


def test_density_option_is_checked():
    sim = simulate(n_frames=200, locs_per_frame=20, drift="none", n_filaments=3, field_nm=3000, rng=1)
    with pytest.raises(ValueError, match="density must be 'auto', 'isotropic' or 'oriented', got 'sharp'"):
        estimate_drift(sim.locs, method="smss-bayes", density="sharp")
