"""The neighbour count equals a brute-force count over every pair."""

import numpy as np
import pytest

from smlm_drift.estimators.quality import revisit_counts
from smlm_drift.estimators.quality.revisit_counts import gap_neighbour_counts


@pytest.mark.parametrize("chunk_pairs", [revisit_counts.CHUNK_PAIRS, 7])  # 7: many chunks, some one range long
@pytest.mark.parametrize("radius_nm", [0.5, 7.0, 40.0])
def test_counts_equal_brute_force(radius_nm, chunk_pairs, monkeypatch):
    monkeypatch.setattr(revisit_counts, "CHUNK_PAIRS", chunk_pairs)
    rng = np.random.default_rng(5)
    n = 3000
    # clustered and spread points, some exactly on cell edges and duplicated
    xy = np.concatenate([rng.normal(100, 15, (n // 2, 2)), rng.uniform(-300, 500, (n // 2, 2))])
    xy[:50] = np.round(xy[:50] / radius_nm) * radius_nm
    xy[50:60] = xy[60:70]
    frames = rng.integers(0, 200, n)
    sample = rng.choice(n, 400, replace=False)
    got = gap_neighbour_counts(xy, frames, sample, radius_nm=radius_nm, min_gap_frames=10)
    d2 = ((xy[sample, None, :] - xy[None, :, :]) ** 2).sum(axis=-1)
    far = np.abs(frames[sample, None] - frames[None, :]) >= 10
    expected = np.count_nonzero((d2 <= radius_nm**2) & far, axis=1)
    np.testing.assert_array_equal(got, expected)
    assert expected.sum() > 0  # the case has neighbours to count


def test_empty_sample_counts_nothing():
    xy = np.zeros((5, 2))
    assert gap_neighbour_counts(xy, np.arange(5), np.array([], dtype=int), radius_nm=1.0,
                                min_gap_frames=1).shape == (0,)


def test_checkpoints_count_the_pairs_up_to_their_total(monkeypatch):
    monkeypatch.setattr(revisit_counts, "CHUNK_PAIRS", 500)
    rng = np.random.default_rng(1)
    xy = rng.normal(0, 20, (2000, 2))
    calls = []
    gap_neighbour_counts(xy, rng.integers(0, 100, 2000), np.arange(300), radius_nm=10.0, min_gap_frames=10,
                         checkpoint=lambda done, total: calls.append((done, total)))
    done = [d for d, _ in calls]
    assert len(calls) > 3 and done[0] == 0 and done == sorted(done)
    assert calls[-1][0] == calls[-1][1] > 0  # ends complete

    class Cancelled(Exception):
        pass

    def cancel(done, total):
        if done > 0:
            raise Cancelled

    with pytest.raises(Cancelled):  # a cancel takes effect inside the count
        gap_neighbour_counts(xy, rng.integers(0, 100, 2000), np.arange(300), radius_nm=10.0, min_gap_frames=10,
                             checkpoint=cancel)
