"""Fixtures of the estimator tests: the bundled real bead time series and its reference trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import smlm_drift
from smlm_drift import read_localizations

BEADS_CSV = Path(smlm_drift.__file__).parent / "_napari/samples/beads-cage-drift-tang2024/bead_locs_3.csv"


@pytest.fixture
def record_options(monkeypatch):
    """``record(method, keys)``: from then on every run of `method` (the full run and the split halves)
    appends the options it was given among `keys` (a name: that option's value) to the returned list."""
    import functools

    from smlm_drift.estimators import registry

    def record(method, keys):
        calls = []
        original = registry.METHODS[method]

        @functools.wraps(original)  # the same options
        def recorded(locs, **options):
            calls.append(options.get(keys) if isinstance(keys, str) else
                         {k: v for k, v in options.items() if k in keys})
            return original(locs, **options)

        monkeypatch.setitem(registry.METHODS, method, recorded)
        return calls

    return record


@pytest.fixture(scope="session")
def real_beads(_bead_traces):
    """The bundled bead time series (4,960 localizations, 240 frames) and an independent reference: the
    localizations grouped into beads by proximity (beads are microns apart), each bead's trajectory about
    its mean, averaged over the 7 beads seen in at least 200 frames (its own noise:
    :func:`real_beads_reference_noise_nm`)."""
    locs, traces = _bead_traces
    return locs, np.nanmean(traces, axis=0)


@pytest.fixture(scope="session")
def real_beads_reference_noise_nm(_bead_traces):
    """RMS noise (nm per axis) of the beads' mean trajectory: per frame the spread of the single beads
    about it over the number of beads seen there (~1.3 nm)."""
    _, traces = _bead_traces
    resid = traces - np.nanmean(traces, axis=0)
    seen = np.sum(np.isfinite(traces[:, :, 0]), axis=0)
    variance = np.nansum(resid**2, axis=0) / np.maximum(seen - 1, 1)[:, None] / np.maximum(seen, 1)[:, None]
    return float(np.sqrt(np.mean(variance[seen >= 2])))


@pytest.fixture(scope="session")
def _bead_traces():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    locs = read_localizations(BEADS_CSV)
    xy = locs.positions_nm(("x", "y"))
    pairs = cKDTree(xy).query_pairs(300.0, output_type="ndarray")
    n = len(xy)
    _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)))
    beads = np.flatnonzero(np.bincount(label) >= 200)
    assert len(beads) >= 5
    traces = []
    for b in beads:
        sel = label == b
        trace = np.full((locs.last_frame + 1, 2), np.nan)
        trace[locs.frame[sel]] = xy[sel]
        traces.append(trace - np.nanmean(trace, axis=0))
    return locs, np.array(traces)
