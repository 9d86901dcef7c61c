"""``auto`` picks the method the benchmarks favour for the kind of data."""

import numpy as np

from smlm_drift import LocalizationTable
from smlm_drift.estimators.auto import estimated_on_time_frames, resolve_auto
from smlm_drift.simulate import simulate


def test_on_time_estimate_tracks_the_truth():
    for on_time in (1.5, 5.0):
        sim = simulate(n_frames=2000, locs_per_frame=10, on_time_frames=on_time, drift="none", rng=3)
        assert abs(estimated_on_time_frames(sim.locs) - on_time) < 0.35 * on_time


def test_auto_choices():
    blinking = simulate(n_frames=1000, locs_per_frame=10, on_time_frames=1.5, drift="none", rng=4)
    tracks = simulate(n_frames=1000, locs_per_frame=10, on_time_frames=8.0, drift="none", rng=5)
    assert resolve_auto(blinking.locs) == "smss-bayes"
    assert resolve_auto(tracks.locs) == "plss-tracks"
    one_frame = LocalizationTable.from_arrays(frame=np.zeros(5, int), x_nm=np.arange(5.0), y_nm=np.zeros(5))
    assert resolve_auto(one_frame) == "rcc"
