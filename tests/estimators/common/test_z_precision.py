"""The axial precision of a table: its column, or the z scatter of consecutive-frame links."""

import numpy as np
import pytest

from smlm_drift.estimators.common.linking import link_frames
from smlm_drift.estimators.common.z_precision import (
    FALLBACK_Z_OVER_LATERAL,
    Z_UNCERTAINTY_COLUMN,
    z_precision_nm,
    z_uncertainty_nm,
)
from smlm_drift.simulate import simulate
from smlm_drift.table import LocalizationTable

#: The links' estimate of the axial precision, relative to the simulated one (wrong links widen it).
TOL_LINKS_FRACTION = 0.1


@pytest.fixture(scope="module")
def sim():
    return simulate(n_frames=1_000, locs_per_frame=10.0, on_time_frames=3.0, sigma_nm=10.0, three_d=True,
                    sigma_z_nm=25.0, drift="none", rng=5)


def test_column_is_read(sim):
    values = z_uncertainty_nm(sim.locs)
    np.testing.assert_array_equal(values, sim.locs.columns[Z_UNCERTAINTY_COLUMN])
    assert z_precision_nm(sim.locs, links=np.empty((0, 2), np.int64), lateral_sigma_nm=10.0).source == "column"


def test_links_measure_the_axial_precision(sim):
    locs = sim.locs
    bare = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm, y_nm=locs.y_nm, z_nm=locs.z_nm)
    links = link_frames(bare.positions_nm(("x", "y")), bare.frame, link_radius_nm=40.0, gap_frames=1)
    p = z_precision_nm(bare, links=links, lateral_sigma_nm=10.0)
    assert p.source == "links" and p.per_loc_nm is None
    assert p.sigma_nm == pytest.approx(25.0, rel=TOL_LINKS_FRACTION)


def test_without_links_or_column_the_precision_is_assumed(sim):
    locs = sim.locs
    bare = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm, y_nm=locs.y_nm, z_nm=locs.z_nm)
    p = z_precision_nm(bare, links=np.empty((0, 2), np.int64), lateral_sigma_nm=8.0)
    assert p.source == "assumed" and p.sigma_nm == pytest.approx(FALLBACK_Z_OVER_LATERAL * 8.0)


def test_bad_column_entries_take_the_median():
    locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=[0, 1, 2], y_nm=[0, 1, 2], z_nm=[0, 1, 2],
                                         extra={Z_UNCERTAINTY_COLUMN: [20.0, np.nan, -1.0]})
    np.testing.assert_array_equal(z_uncertainty_nm(locs), [20.0, 20.0, 20.0])


def test_a_2d_table_has_no_axial_precision():
    locs = LocalizationTable.from_arrays(frame=[0, 1], x_nm=[0, 1], y_nm=[0, 1])
    with pytest.raises(ValueError, match="no z column"):
        z_precision_nm(locs, links=np.empty((0, 2), np.int64), lateral_sigma_nm=10.0)
