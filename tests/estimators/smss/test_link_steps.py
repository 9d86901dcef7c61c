"""Consecutive-frame links as step measurements: information per frame pair, prior combination, linearisation."""

import numpy as np
import pytest

from smlm_drift.estimators.smss.link_steps import (
    LINK_ACROSS_FACTOR,
    LINK_WEIGHT_FACTOR,
    link_information,
    linked_fraction,
    step_potentials,
)


def test_isotropic_links_combine_with_the_prior_per_axis():
    # frame pair 0: one link moving (1, -2) px; pair 1: none.  sigma chosen so a full link has variance 2 px^2
    positions = np.array([[0.0, 0.0], [1.0, -2.0], [5.0, 5.0]])
    frames = np.array([0, 1, 2])
    info = link_information(positions, frames, np.array([[0, 1]]), first_frame=0, n_pairs=2, sigma_nm=1.0,
                            grid_nm=1.0)
    assert linked_fraction(info) == 0.5
    q = 4.0  # prior variance px^2
    mu, tau = step_potentials(info, np.array([2.0, 2.0]), 3)
    r = LINK_WEIGHT_FACTOR * 2.0  # the link's variance at its reduced weight
    np.testing.assert_allclose(mu[0], np.array([1.0, -2.0]) * q / (q + r))
    np.testing.assert_allclose(tau[0], [np.sqrt(q * r / (q + r))] * 2)
    np.testing.assert_allclose(mu[1], [0.0, 0.0])
    np.testing.assert_allclose(tau[1], [2.0, 2.0])


def test_oriented_links_count_fully_along_the_structure():
    positions = np.array([[0.0, 0.0], [3.0, 4.0]])
    frames = np.array([0, 1])
    along_x = np.array([[1.0, 0.0]])
    ixx, iyy, ixy, hx, hy = link_information(positions, frames, np.array([[0, 1]]), first_frame=0, n_pairs=1,
                                             sigma_nm=1.0, grid_nm=1.0, directions=along_x)
    assert ixx[0] == pytest.approx(0.5)  # 1 / (2 sigma^2)
    assert iyy[0] == pytest.approx(0.5 / LINK_ACROSS_FACTOR)
    assert ixy[0] == pytest.approx(0.0)
    assert (hx[0], hy[0]) == pytest.approx((1.5, 4 * 0.5 / LINK_ACROSS_FACTOR))


def test_linearised_cross_term_is_exact_at_the_joint_mean():
    # two links on a structure at 30 degrees: a full 2x2 information matrix; at the joint posterior mean the
    # per-axis (separable) potentials give back that mean
    rng = np.random.default_rng(0)
    positions = rng.normal(0, 3, (4, 2))
    frames = np.array([0, 0, 1, 1])
    links = np.array([[0, 2], [1, 3]])
    e = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    info = link_information(positions, frames, links, first_frame=0, n_pairs=1, sigma_nm=1.5, grid_nm=1.0,
                            directions=np.array([e, e]))
    ixx, iyy, ixy, hx, hy = (v[0] for v in info)
    q = 9.0
    joint = np.linalg.solve(np.array([[ixx + 1 / q, ixy], [ixy, iyy + 1 / q]]), np.array([hx, hy]))
    mu, _ = step_potentials(info, np.array([3.0, 3.0]), 2, current_step_px=joint[None, :])
    np.testing.assert_allclose(mu[0], joint)
