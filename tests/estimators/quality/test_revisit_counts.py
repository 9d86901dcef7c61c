"""The neighbour count equals a brute-force count over every pair."""

import numpy as np
import pytest

from smlm_drift.estimators.quality import revisit_counts
from smlm_drift.estimators.quality.revisit_counts import gap_neighbour_counts


@pytest.mark.parametrize("chunk_pairs", [revisit_counts.CHUNK_PAIRS, 7])  # 7: many chunks, some one range long
@pytest.mark.parametrize("radius_nm", [0.5, 7.0, 40.0])
@pytest.mark.parametrize("layout", ["C", "F"])  # F: a table's positions
def test_counts_equal_brute_force(radius_nm, chunk_pairs, layout, monkeypatch):
    monkeypatch.setattr(revisit_counts, "CHUNK_PAIRS", chunk_pairs)
    rng = np.random.default_rng(5)
    n = 3000
    # clustered and spread points, some exactly on cell edges and duplicated
    xy = np.concatenate([rng.normal(100, 15, (n // 2, 2)), rng.uniform(-300, 500, (n // 2, 2))])
    xy[:50] = np.round(xy[:50] / radius_nm) * radius_nm
    xy[50:60] = xy[60:70]
    frames = rng.integers(0, 200, n)
    sample = rng.choice(n, 400, replace=False)
    got = gap_neighbour_counts(np.asarray(xy, order=layout), frames, sample, radius_nm=radius_nm, min_gap_frames=10)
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


def test_a_count_stopped_at_a_total_is_exact_for_the_rows_it_reached(monkeypatch):
    monkeypatch.setattr(revisit_counts, "CHUNK_PAIRS", 200)
    rng = np.random.default_rng(3)
    xy = rng.normal(0, 10, (3000, 2))  # dense: every sampled row has many neighbours
    frames = rng.integers(0, 300, 3000)
    sample = rng.choice(3000, 400, replace=False)
    full = gap_neighbour_counts(xy, frames, sample, radius_nm=5.0, min_gap_frames=10)
    stop = int(full.sum() // 4)
    part = gap_neighbour_counts(xy, frames, sample, radius_nm=5.0, min_gap_frames=10, stop_at_total=stop)
    assert stop <= part.sum() < full.sum()
    reached = np.flatnonzero(part)  # rows are taken in sample order; a row reached is counted whole
    last = reached.max()
    np.testing.assert_array_equal(part[:last], full[:last])
    assert part[last] <= full[last] and not part[last + 1:].any()


def test_the_revisit_fraction_is_the_same_when_the_count_stops_at_the_cap(monkeypatch):
    """structure_revisits stops counting once the mean reaches chance + 1 (the cap of the fraction): the
    result must equal the full count's."""
    from smlm_drift.estimators.quality import sufficiency
    from smlm_drift.simulate import simulate_preset

    locs = simulate_preset("dna-paint", n_frames=3000, rng=4).locs
    stopped = sufficiency.structure_revisits(locs)
    calls = []
    full_counts = revisit_counts.gap_neighbour_counts

    def never_stop(*args, stop_at_total=None, **kwargs):
        calls.append(stop_at_total)
        return full_counts(*args, **kwargs)

    monkeypatch.setattr(sufficiency, "gap_neighbour_counts", never_stop)
    full = sufficiency.structure_revisits(locs)
    assert calls and calls[0] is not None  # the cap was asked for
    assert stopped == full and full.fraction == 1.0  # dense sites: the cap is reached
