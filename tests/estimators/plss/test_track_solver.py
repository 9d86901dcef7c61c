"""plss-tracks' smoothness prior: the banded precision, Whittle's choice of random walk vs smooth drift."""

import numpy as np
import pytest

from smlm_drift.estimators.plss.track_solver import (
    prior_precision,
    solve_track_drift,
    whittle_prior,
)

#: A still sample seen through 1 nm noise: the integrated-random-walk MAP is within this of zero (nm).
TOL_STILL_NM = 0.3
#: A 40 nm jump seen by 5 localizations of 5 nm error per frame, its step freed: RMS error (nm).
TOL_FREED_JUMP_NM = 1.0
#: The conjugate-gradient solve against the dense normal equations, relative to the first frame (nm).
TOL_FIRST_FRAME_NM = 0.01


def test_prior_precision_is_the_sum_of_squared_differences():
    rng = np.random.default_rng(0)
    d = rng.normal(size=12)
    for order, q in ((1, 2.0), (2, 0.5)):
        p = prior_precision(12, step_variance_nm2=q, order=order)
        assert np.isclose(d @ (p @ d), np.sum(np.diff(d, n=order) ** 2) / q)


def test_whittle_prior_tells_a_random_walk_from_smooth_drift():
    rng = np.random.default_rng(1)
    n = 4000
    noise = 1.0
    walk = np.cumsum(rng.normal(0, 2.0, n)) + rng.normal(0, noise, n)
    t = np.arange(n) / n
    smooth = 80 * np.sin(2 * np.pi * t) + 30 * t**2 + rng.normal(0, noise, n)
    order_walk, q_walk = whittle_prior(walk, noise**2)
    order_smooth, _ = whittle_prior(smooth, noise**2)
    assert order_walk == 1 and 2.0 < q_walk < 6.0  # true step variance 4 nm^2
    assert order_smooth == 2


def test_smooth_prior_keeps_a_steady_velocity_free():
    # one group seen in every frame, moving steadily: the order-2 prior must not shrink the velocity
    n = 500
    rng = np.random.default_rng(2)
    truth = 0.2 * np.arange(n)
    values = truth + rng.normal(0, 1.0, n)
    est = solve_track_drift(np.concatenate([values, np.full(n, 5.0)]), np.ones(2 * n),
                            np.concatenate([np.arange(n), np.arange(n)]), np.concatenate([np.zeros(n, int),
                                                                                           np.ones(n, int)]),
                            n_frames=n, step_variance_nm2=1e-8, order=2)
    # group 1 sits still at 5 nm in every frame, so D is the motion of group 0 relative to it, up to a constant
    residual = (est - est.mean()) - (truth - truth.mean()) / 2
    assert np.sqrt(np.mean(residual**2)) < TOL_STILL_NM


def test_velocity_prior_stops_a_short_track_from_extrapolating():
    # one molecule seen in frames 0-2 moving 5 nm per frame, nothing else in 1000 frames
    frames = np.arange(3)
    values = 5.0 * frames
    free = solve_track_drift(values, np.ones(3), frames, np.zeros(3, int), n_frames=1000, step_variance_nm2=1e-4)
    held = solve_track_drift(values, np.ones(3), frames, np.zeros(3, int), n_frames=1000, step_variance_nm2=1e-4,
                             velocity_std_nm=1.0 / 999)
    assert np.ptp(free) > 1000  # the free mean velocity carries 5 nm/frame through the acquisition
    assert np.ptp(held) < 50


def test_too_few_tracked_frames_keep_the_first_pass():
    import pytest

    from smlm_drift import LocalizationTable
    from smlm_drift.estimators import estimate_drift_plss_tracks

    # the method itself: estimate_drift refuses such data outright (no structure seen twice; issue 18)
    frame = np.array([10, 11, 12, 3000, 3001, 0, 4000])
    x = np.array([100.0, 101.0, 102.0, 5000.0, 5003.0, 9000.0, 20.0])
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=x, y_nm=x[::-1].copy(), uncertainty_nm=np.full(7, 5.0))
    with pytest.warns(UserWarning, match="frames have localizations linked into tracks"):
        result = estimate_drift_plss_tracks(locs, first_pass="none")
    assert np.all(result.drift_nm == 0)
    # no std is claimed for a trace the tracks did not measure (0 +- 0.13 nm was reported: QA)
    assert result.std_nm is None and result.parameters["first_pass_returned"] is True


def test_weighted_prior_is_the_weighted_sum_and_unit_weights_change_nothing():
    from smlm_drift.estimators.plss.track_solver import free_step_weights

    rng = np.random.default_rng(3)
    d = rng.normal(size=12)
    u = rng.uniform(0.1, 1.0, 11)
    p = prior_precision(12, step_variance_nm2=2.0, order=1, step_weights=u)
    assert np.isclose(d @ (p @ d), np.sum(u * np.diff(d) ** 2) / 2.0)
    # the weighted path (its own mean-velocity term) with unit weights equals the unweighted one
    n = 300
    frames = np.concatenate([np.arange(n), np.arange(n)])
    groups = np.concatenate([np.zeros(n, int), np.ones(n, int)])
    values = np.concatenate([np.cumsum(rng.normal(0, 1, n)), np.full(n, 3.0)]) + rng.normal(0, 1, 2 * n)
    for velocity in (None, 0.01):
        plain = solve_track_drift(values, np.ones(2 * n), frames, groups, n_frames=n, step_variance_nm2=1.0,
                                  velocity_std_nm=velocity)
        unit = solve_track_drift(values, np.ones(2 * n), frames, groups, n_frames=n, step_variance_nm2=1.0,
                                 velocity_std_nm=velocity, step_weights=np.ones(n - 1))
        np.testing.assert_allclose(unit, plain, atol=1e-6)
    assert free_step_weights(10, order=1, jumps=[]) is None
    np.testing.assert_array_equal(free_step_weights(6, order=1, jumps=[3]) < 1, [False, False, True, False, False])
    np.testing.assert_array_equal(free_step_weights(6, order=2, jumps=[3]) < 1, [False, True, True, False])


def test_a_freed_step_follows_a_jump_the_prior_would_smooth():
    from smlm_drift.estimators.plss.track_solver import free_step_weights

    n = 400
    rng = np.random.default_rng(4)
    truth = np.where(np.arange(n) >= 200, 40.0, 0.0)  # a 40 nm stage bump into frame 200
    frames = np.repeat(np.arange(n), 5)
    values = truth[frames] + rng.normal(0, 5.0, len(frames))
    groups = np.zeros(len(frames), int)
    weights = np.full(len(frames), 1 / 25)
    smoothed = solve_track_drift(values, weights, frames, groups, n_frames=n, step_variance_nm2=0.01)
    freed = solve_track_drift(values, weights, frames, groups, n_frames=n, step_variance_nm2=0.01,
                              step_weights=free_step_weights(n, order=1, jumps=[200]))
    err = lambda d: np.sqrt(np.mean(((d - d.mean()) - (truth - truth.mean())) ** 2))  # noqa: E731
    assert err(freed) < TOL_FREED_JUMP_NM < err(smoothed)


@pytest.mark.parametrize("rows", [2, 3])  # the random walk's tridiagonal and the smooth prior's pentadiagonal
def test_the_preconditioner_factored_once_solves_like_solveh_banded(rows):
    """The CG preconditioner factors its band matrix once and reuses the factor: the same LAPACK steps as
    solveh_banded, so the solution must be the same bit for bit (the rounds' regrouping depends on it)."""
    from scipy.linalg import solveh_banded

    from smlm_drift.estimators.plss.track_solver import _banded_solver

    rng = np.random.default_rng(rows)
    n = 5000
    banded = np.zeros((rows, n))
    banded[-1] = rng.uniform(2.5, 6.0, n)  # diagonally dominant: positive definite
    for offset in range(1, rows):
        banded[rows - 1 - offset, offset:] = rng.uniform(-1.0, 1.0, n - offset)
    solve = _banded_solver(banded)
    for _ in range(3):
        v = rng.normal(0, 1, n)
        np.testing.assert_array_equal(solve(v), solveh_banded(banded, v, lower=False))


#: A stiff smooth prior's MAP by the iterations agrees with the dense solve of the same equations within
#: this (nm, both relative to the first frame).
TOL_STIFF_NM = 0.05


def _dense_solution(values, weights, frame, group, *, n_frames, q, order, velocity=None):
    """The track model's normal equations solved densely, the constant fixed by D(0) = 0 (nm)."""
    from scipy.sparse import csr_matrix

    n_groups = int(group.max()) + 1
    data = csr_matrix((weights, (frame, group)), shape=(n_frames, n_groups)).toarray()
    w_d, w_p = data.sum(axis=1), data.sum(axis=0)
    a = np.diag(w_d) - data @ np.diag(1 / w_p) @ data.T + prior_precision(n_frames, step_variance_nm2=q,
                                                                          order=order).toarray()
    u = np.zeros(n_frames)
    u[[0, -1]] = -1, 1
    if order == 2:
        a += np.outer(u, u) / (velocity**2 * (n_frames - 1) ** 2)
    else:  # the mean velocity left free: steps N(v, q), v maximised out
        a -= np.outer(u, u) / (q * (n_frames - 1))
    b_d = np.bincount(frame, weights=weights * values, minlength=n_frames)
    b_p = np.bincount(group, weights=weights * values, minlength=n_groups)
    rhs = b_d - data @ (b_p / w_p)
    a[0, :] = 0
    a[0, 0] = 1.0
    rhs[0] = 0.0
    return np.linalg.solve(a, rhs)


def test_a_stiff_smooth_prior_solves_like_the_dense_equations_and_holds_the_mean():
    """Order 2 with a velocity-change variance of 4e-7 nm^2 (what Whittle learns on smooth drift): the
    constant shared by the drift and every group's position is held at a zero mean, where a ridge of
    ~1e-17 of the prior's scale let the iterations wander off by 1e4-1e5 nm (a half of the storm preset)."""
    rng = np.random.default_rng(3)
    n_frames, n_groups = 2000, 400
    truth = 60 * np.sin(np.arange(n_frames) / 400.0)
    sites = rng.uniform(0, 5000, n_groups)
    starts = rng.integers(0, n_frames - 3, 3000)
    frame = np.concatenate([starts + k for k in range(3)])
    group = np.concatenate([np.arange(3000) % n_groups] * 3)
    values = sites[group] + truth[frame] + rng.normal(0, 10.0, len(frame))
    weights = np.full(len(frame), 0.01)
    q, velocity = 4e-7, 0.05
    est = solve_track_drift(values, weights, frame, group, n_frames=n_frames, step_variance_nm2=q, order=2,
                            velocity_std_nm=velocity, initial_nm=truth + 5.0)
    dense = _dense_solution(values, weights, frame, group, n_frames=n_frames, q=q, order=2, velocity=velocity)
    assert abs(est.mean()) < TOL_STIFF_NM
    assert np.max(np.abs((est - est[0]) - dense)) < TOL_STIFF_NM


def test_the_first_frame_is_solved_with_the_rest_from_a_start_that_is_off_there():
    """A start whose first frame is off by 3 nm from the rest (a previous round's estimate): with D(0) pinned
    that offset is a slow mode of the iterations (everything but frame 0 moving together against one prior
    term), which the relative tolerance stopped short of where the right-hand side is large (a 3 um drift
    here: 2.9 nm left; 0.55 nm in plss-tracks' first solve on 9 M localizations).  With the mean held instead, the first frame is solved like the others: within
    TOL_FIRST_FRAME_NM of the dense solution."""
    rng = np.random.default_rng(5)
    n_frames, n_groups, per_frame = 2000, 200, 40
    truth = 3000 * np.sin(np.arange(n_frames) / 300.0)
    frame = np.repeat(np.arange(n_frames), per_frame)
    group = rng.integers(0, n_groups, len(frame))
    sites = rng.uniform(0, 20000, n_groups)
    values = sites[group] + truth[frame] + rng.normal(0, 5.0, len(frame))
    weights = np.full(len(frame), 1 / 25)
    q, velocity = 1.0, 0.05
    start = truth + rng.normal(0, 2.0, n_frames)
    start[1:] += 3.0
    est = solve_track_drift(values, weights, frame, group, n_frames=n_frames, step_variance_nm2=q, order=2,
                            velocity_std_nm=velocity, initial_nm=start)
    dense = _dense_solution(values, weights, frame, group, n_frames=n_frames, q=q, order=2, velocity=velocity)
    assert np.max(np.abs((est - est[0]) - dense)) < TOL_FIRST_FRAME_NM


def test_the_frame_and_group_sums_add_like_bincount():
    """The right-hand side and the information per frame and group come from one compiled pass: the same
    additions in the same order as np.bincount, so the same numbers bit for bit (the rounds' regrouping depends
    on them)."""
    from smlm_drift.estimators.plss.track_solver import _frame_group_sums

    rng = np.random.default_rng(11)
    n, n_frames, n_groups = 50_000, 700, 90
    weights, values = rng.uniform(0.01, 1.0, n), rng.normal(0.0, 300.0, n)
    frame, group = rng.integers(0, n_frames, n), rng.integers(0, n_groups, n)
    by_frame, by_group = _frame_group_sums(weights, values, frame, group, n_frames, n_groups)
    np.testing.assert_array_equal(by_frame, np.bincount(frame, weights=weights * values, minlength=n_frames))
    np.testing.assert_array_equal(by_group, np.bincount(group, weights=weights * values, minlength=n_groups))
    by_frame, by_group = _frame_group_sums(weights, None, frame, group, n_frames, n_groups)
    np.testing.assert_array_equal(by_frame, np.bincount(frame, weights=weights, minlength=n_frames))
    np.testing.assert_array_equal(by_group, np.bincount(group, weights=weights, minlength=n_groups))
