import numpy as np
import pytest

from smlm_drift import DriftResult, LocalizationTable, drift_rmse_nm, frc_curve


def test_rmse_ignores_global_offset():
    frames = np.arange(100)
    truth = np.column_stack([np.sin(frames / 10) * 50, frames * 0.3])
    est = truth + np.array([17.0, -4.0])
    assert drift_rmse_nm(est, truth) == pytest.approx(0.0, abs=1e-12)


def test_rmse_analytic_value():
    truth = np.zeros((4, 2))
    est = np.array([[1.0, 0], [-1, 0], [1, 0], [-1, 0]])  # x errors +-1 (mean 0), y 0
    assert drift_rmse_nm(est, truth) == pytest.approx(np.sqrt(0.5))


def test_rmse_on_common_frames_of_results():
    a = DriftResult(frames=np.arange(0, 10), drift_nm=np.zeros((10, 2)))
    b = DriftResult(frames=np.arange(5, 15), drift_nm=np.column_stack([np.arange(10.0), np.zeros(10)]))
    # common frames 5..9: b's x is 0..4, error spread about the mean: std of 0..4 = sqrt(2)
    assert drift_rmse_nm(a, b) == pytest.approx(np.sqrt(2.0 / 2))


def test_frc_resolution_tracks_blur():
    rng = np.random.default_rng(3)
    sites = rng.uniform(0, 4000, (400, 2))
    idx = rng.integers(0, len(sites), 40000)
    res = []
    for sigma in (5.0, 20.0):
        xy = sites[idx] + rng.normal(0, sigma, (len(idx), 2))
        t = LocalizationTable.from_arrays(frame=np.zeros(len(idx), int), x_nm=xy[:, 0], y_nm=xy[:, 1])
        res.append(frc_curve(t, pixel_nm=2.0, rng=1).resolution_nm)
    assert res[0] < res[1]
    # FRC resolution of point sites blurred by sigma is of the order of a few sigma
    assert 5 < res[0] < 40 and 20 < res[1] < 120


def test_an_frc_without_a_crossing_says_why_in_words():
    rng = np.random.default_rng(4)
    beads = rng.uniform(0, 4000, (20, 2))  # a few bright beads, 1 nm precision: the halves agree everywhere
    xy = beads[rng.integers(0, len(beads), 20000)] + rng.normal(0, 1.0, (20000, 2))
    t = LocalizationTable.from_arrays(frame=np.zeros(len(xy), int), x_nm=xy[:, 0], y_nm=xy[:, 1])
    curve = frc_curve(t, pixel_nm=20.0, rng=1)
    assert np.isnan(curve.resolution_nm)
    assert curve.finest_nm == pytest.approx(1 / curve.frequency_per_nm[-1])
    assert curve.text.startswith(f"not measurable: the FRC never drops below the threshold down to "
                                 f"{curve.finest_nm:.0f} nm")
    sites = rng.uniform(0, 4000, (400, 2))
    blurred = sites[rng.integers(0, 400, 40000)] + rng.normal(0, 20.0, (40000, 2))
    measured = frc_curve(LocalizationTable.from_arrays(frame=np.zeros(40000, int), x_nm=blurred[:, 0],
                                                       y_nm=blurred[:, 1]), pixel_nm=2.0, rng=1)
    assert measured.text == f"{measured.resolution_nm:.1f} nm"


def test_frc_needs_data():
    t = LocalizationTable.from_arrays(frame=[0], x_nm=[1.0], y_nm=[1.0])
    with pytest.raises(ValueError, match="at least 2"):
        frc_curve(t)


def test_frc_reports_each_step_and_can_be_cancelled_in_between():
    from smlm_drift.metrics import FRC_STEPS

    rng = np.random.default_rng(3)
    locs = LocalizationTable.from_arrays(frame=np.zeros(5000, int), x_nm=rng.uniform(0, 5000, 5000),
                                         y_nm=rng.uniform(0, 5000, 5000))
    seen = []
    frc_curve(locs, rng=0, checkpoint=lambda done, total: seen.append((done, total)))
    assert seen == [(k, FRC_STEPS) for k in range(1, FRC_STEPS + 1)]

    class Stop(Exception):
        pass

    for stop_at in (2, FRC_STEPS - 1):  # after the first render; in the last block of ring sums
        def stop(done, total, stop_at=stop_at):
            if done == stop_at:
                raise Stop

        with pytest.raises(Stop):
            frc_curve(locs, rng=0, checkpoint=stop)


#: Largest difference per ring between the single- and double-precision FRC (measured 4e-8 on the bundled
#: beads and the thesis and dna-paint presets).
FRC_SINGLE_PRECISION_TOL = 1e-6


def test_single_precision_frc_is_the_double_precision_curve():
    rng = np.random.default_rng(5)
    sites = rng.uniform(0, 6000, (600, 2))
    idx = rng.integers(0, len(sites), 30000)
    xy = sites[idx] + rng.normal(0, 8.0, (len(idx), 2))
    t = LocalizationTable.from_arrays(frame=np.zeros(len(idx), int), x_nm=xy[:, 0], y_nm=xy[:, 1])
    single = frc_curve(t, pixel_nm=2.0, rng=1)  # the default
    double = frc_curve(t, pixel_nm=2.0, rng=1, dtype=np.float64)
    np.testing.assert_array_equal(single.frequency_per_nm, double.frequency_per_nm)
    np.testing.assert_allclose(single.frc, double.frc, rtol=0, atol=FRC_SINGLE_PRECISION_TOL)
    assert single.resolution_nm == pytest.approx(double.resolution_nm, rel=1e-6)  # interpolated between rings
