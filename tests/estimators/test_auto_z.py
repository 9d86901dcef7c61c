"""`auto` and every method keep z: ``estimate_z=None`` means "when the table has z"."""

import numpy as np
import pytest

from smlm_drift.estimators import METHODS, estimate_drift
from smlm_drift.estimators.auto import resolve_auto
from smlm_drift.estimators.registry import method_options
from smlm_drift.metrics import drift_rmse_per_axis_nm
from smlm_drift.simulate import simulate

#: Every method on a small 3D set with a 80 nm focus drift: z within this (nm; smss1d/2d and the
#: cross-correlations are the coarse ones).
TOL_Z_ANY_METHOD_NM = 8.0
#: Frame-to-frame PLSS sums relative drift, so its error grows like the square root of time (the thesis's
#: diagnosis; plss-tracks removes it): z within this (nm).
TOL_Z_PLSS_NM = 30.0


@pytest.fixture(scope="module")
def sim_3d():
    return simulate(structure="filaments", n_filaments=15, field_nm=6_000.0, n_frames=2_000, locs_per_frame=20.0,
                    on_time_frames=1.5, sigma_nm=10.0, drift="smooth", drift_max_nm=100.0, three_d=True,
                    z_scatter_nm=10.0, sigma_z_nm=25.0, z_drift_max_nm=80.0, rng=11)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_has_estimate_z_defaulting_to_the_table(method):
    options = {o.name: o for o in method_options(method)}
    assert "estimate_z" in options and options["estimate_z"].default is None


@pytest.mark.parametrize("method", ["auto", *sorted(METHODS)])
def test_every_method_returns_z_for_a_3d_table(sim_3d, method):
    result = estimate_drift(sim_3d.locs, method=method)
    assert result.axes == ("x", "y", "z")
    tolerance = TOL_Z_PLSS_NM if method == "plss" else TOL_Z_ANY_METHOD_NM
    assert drift_rmse_per_axis_nm(result, sim_3d.truth.drift)["z"] < tolerance
    if result.std_nm is not None:
        assert result.std_nm.shape == (result.n_frames, 3)


def test_auto_picks_a_z_method_and_says_which(sim_3d):
    result = estimate_drift(sim_3d.locs, method="auto")
    assert result.parameters["auto"] == resolve_auto(sim_3d.locs)
    assert result.std_nm is not None and np.all(np.isfinite(result.std_nm[:, 2]))


@pytest.mark.parametrize("method", ["auto", "smss-bayes", "plss-tracks"])
def test_z_is_left_out_only_when_asked(sim_3d, method):
    assert estimate_drift(sim_3d.locs, method=method, estimate_z=False).axes == ("x", "y")


@pytest.mark.parametrize("method", ["smss-bayes", "smss2d", "smss1d", "plss-tracks", "rcc"])
def test_z_asked_of_a_2d_table_names_the_fix(sim_3d, method):
    locs = sim_3d.locs
    from smlm_drift.table import LocalizationTable

    flat = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm, y_nm=locs.y_nm)
    with pytest.raises(ValueError, match="estimate_z=True but the table has no z column; pass estimate_z=False"):
        estimate_drift(flat, method=method, estimate_z=True)


def test_a_method_that_drops_z_is_refused(sim_3d, monkeypatch):
    from smlm_drift.estimators import registry

    real = registry.METHODS["dcc"]

    def lateral_only(locs, **options):
        return real(locs, **{**options, "estimate_z": False})

    lateral_only.__wrapped__ = real  # keep the option list of the real estimator
    monkeypatch.setitem(registry.METHODS, "dcc", lateral_only)
    monkeypatch.setattr(registry, "method_options", lambda name: method_options(name) if name != "dcc" else [])
    with pytest.raises(ValueError, match="'dcc' returned no z drift for a table with z; pass estimate_z=False"):
        estimate_drift(sim_3d.locs, method="dcc")
