"""Every registered method recovers an injected drift on data it is meant for; options and old names."""

import warnings

import numpy as np
import pytest

from smlm_drift import DriftResult, LocalizationTable, drift_rmse_nm
from smlm_drift.estimators import METHODS, estimate_drift, method_options
from smlm_drift.simulate import simulate

#: Per method: the data set it is meant for and the drift RMSE it must reach there (nm).  Measured when
#: this table was written: dcc 4.3, mcc 1.1, rcc 1.1, smss1d 11.8, smss2d 1.1, smss-bayes 0.6 (filaments);
#: plss-tracks 1.1 (sites); plss < 0.1 (fiducials).  A method added to METHODS without an entry fails.
GROUND_TRUTH = {
    "dcc": ("filaments", 8.0),
    "mcc": ("filaments", 2.5),
    "rcc": ("filaments", 2.5),
    "smss1d": ("filaments", 20.0),
    "smss2d": ("filaments", 2.5),
    "smss-bayes": ("filaments", 1.5),
    "plss": ("fiducials", 0.5),
    "plss-tracks": ("sites", 2.5),
}


def _fiducials() -> tuple[LocalizationTable, DriftResult]:
    """60 molecules that stay on (fiducials), drifting at a constant 0.9 nm per frame for 200 frames."""
    rng = np.random.default_rng(3)
    n_mol, n_frames = 60, 200
    sites = rng.uniform(0, 5000, (n_mol, 2))
    frame = np.repeat(np.arange(n_frames), n_mol)
    drift = np.arange(n_frames)[:, None] * np.array([0.8, -0.4])
    xy = np.tile(sites, (n_frames, 1)) + drift[frame] + rng.normal(0, 2.0, (len(frame), 2))
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1],
                                         uncertainty_nm=np.full(len(frame), 2.0))
    return locs, DriftResult(frames=np.arange(n_frames), drift_nm=drift)


@pytest.fixture(scope="module")
def data_sets() -> dict[str, tuple[LocalizationTable, DriftResult]]:
    filaments = simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=150, n_filaments=12,
                         field_nm=6000, rng=41)
    sites = simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=2000,
                     locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=100, rng=43)
    return {"filaments": (filaments.locs, filaments.truth.drift), "sites": (sites.locs, sites.truth.drift),
            "fiducials": _fiducials()}


@pytest.mark.parametrize("method", sorted(METHODS))
def test_method_recovers_an_injected_drift(method, data_sets):
    name, tolerance_nm = GROUND_TRUTH[method]
    locs, truth = data_sets[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(locs, method=method)
    assert result.method == method
    assert drift_rmse_nm(result, truth) < tolerance_nm
    assert result.frames[0] == locs.first_frame and result.frames[-1] == locs.last_frame
    assert not result.drift_nm[0].any()


@pytest.mark.parametrize("name, expected", [("filaments", "smss-bayes"), ("sites", "plss-tracks"),
                                            ("fiducials", "plss-tracks")])
def test_auto_runs_the_method_for_the_data_and_records_it(name, expected, data_sets):
    locs, truth = data_sets[name]
    result = estimate_drift(locs, method="auto")
    assert result.parameters["auto"] == expected == result.method
    assert drift_rmse_nm(result, truth) < GROUND_TRUTH[expected][1]


def test_options_are_keyword_names_with_units_and_the_old_names_still_work(data_sets):
    locs, truth = data_sets["filaments"]
    assert [o.name for o in method_options("rcc")] == [
        "segment_frames", "render_pixel_nm", "blur_sigma_nm", "max_drift_nm", "rmax_nm",
        "max_pair_separation_segments", "interpolation", "estimate_z"]
    new = estimate_drift(locs, method="rcc", render_pixel_nm=25.0, segment_frames=250)
    with pytest.warns(DeprecationWarning, match="render_nm .* deprecated.*render_pixel_nm"):
        old = estimate_drift(locs, method="rcc", render_nm=25.0, segment_frames=250)
    np.testing.assert_array_equal(old.drift_nm, new.drift_nm)
    assert old.parameters["render_pixel_nm"] == 25.0
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['render_px'\] for method 'rcc'"):
        estimate_drift(locs, method="rcc", render_px=25.0)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_number_below_its_limit_is_refused_before_any_work(method):
    locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=[0.0, 1, 2], y_nm=[0.0, 0, 0])
    specs = [o for o in method_options(method) if o.kind in ("int", "float")]
    assert specs, "every estimator has numeric options"
    for spec in specs:
        assert spec.minimum is not None, f"{method}: {spec.name} has no lower limit in its type hint"
        assert spec.label and spec.description, f"{method}: {spec.name} has no label or numpydoc description"
        with pytest.raises(ValueError, match=f"^{spec.name} must be >= "):
            estimate_drift(locs, method=method, **{spec.name: spec.minimum - 1})
