"""plss-tracks' soft site assignment: every event shared among the groups near it by its posterior."""

from __future__ import annotations

import numpy as np

from smlm_drift.estimators.plss.soft_sites import SOFT_MIN_RESPONSIBILITY, SOFT_NEIGHBOURS, soft_site_rows

SIGMA_NM = 8.0


def _events(spec):
    """Localizations from (group, x nm, y nm, first frame, n) per event: every localization at its event's
    position (the event means are then exact), weights 1/sigma^2."""
    pos, group, frame = [], [], []
    for g, x, y, first, n in spec:
        pos += [(x, y)] * n
        group += [g] * n
        frame += list(range(first, first + n))
    return (np.array(pos, dtype=float), np.full(len(pos), SIGMA_NM ** -2), np.array(group), np.array(frame))


def _shares(soft, n):
    """{localization: {group: share}}."""
    out = {i: {} for i in range(n)}
    for r, g, s in zip(soft.rows, soft.group, soft.share):
        out[int(r)][int(g)] = out[int(r)].get(int(g), 0.0) + float(s)
    return out


def test_groups_far_apart_keep_their_events_whole():
    pos, w, group, frame = _events([(0, 0, 0, 0, 4), (0, 1, 0, 10, 5), (1, 300, 0, 3, 4), (1, 301, 1, 20, 3)])
    soft = soft_site_rows(pos, w, group, frame)
    assert sorted(soft.rows.tolist()) == list(range(len(pos)))
    np.testing.assert_array_equal(soft.group, group[soft.rows])
    np.testing.assert_array_equal(soft.share, 1.0)


def test_an_event_between_two_equal_groups_is_shared_evenly():
    # group 0: an event at -6 nm and the border event at 0; group 1: an event at +6 nm of the same size.
    # Without the border event its own group's centre is -6 nm: both candidates fit it equally.
    pos, w, group, frame = _events([(0, -6, 0, 0, 5), (0, 0, 0, 10, 5), (1, 6, 0, 20, 5)])
    shares = _shares(soft_site_rows(pos, w, group, frame), len(pos))
    for i in range(5, 10):
        assert shares[i].keys() == {0, 1}
        np.testing.assert_allclose([shares[i][0], shares[i][1]], [0.5, 0.5], rtol=1e-12)
    for i in range(len(pos)):
        np.testing.assert_allclose(sum(shares[i].values()), 1.0, rtol=1e-12)


def test_an_event_alone_in_its_group_stays_there():
    # group 2 is one event 0.5 nm from group 0's ten: it fits group 0 well, but nothing says it belongs there
    pos, w, group, frame = _events([(0, 0, 0, 10 * k, 5) for k in range(10)] + [(2, 0.5, 0, 200, 4)])
    shares = _shares(soft_site_rows(pos, w, group, frame), len(pos))
    assert all(shares[i] == {2: 1.0} for i in range(50, 54))


def _by_definition(pos, w, group, frame, previous=None):
    """The posterior of every event over its candidate groups, event by event from the localizations; with
    `previous` ({localization: {group: share}}), each group's centre the mean of every event weighted by its
    previous share of the group (the candidates still the groups nearest the own group by their own events)."""
    used = np.flatnonzero(group >= 0)
    events = []  # (group, indices) of runs of consecutive frames within a group
    for g in np.unique(group[used]):
        idx = used[group[used] == g]
        idx = idx[np.argsort(frame[idx], kind="stable")]
        runs = np.split(idx, np.flatnonzero(np.diff(frame[idx]) > 1) + 1)
        events += [(int(g), r) for r in runs]
    if previous is None:
        previous = {int(i): {g: 1.0} for g, r in events for i in r}

    def stats(idx):
        info = w[idx].sum()
        return info, (w[idx, None] * pos[idx]).sum(axis=0) / info

    def part(idx, g):  # the event's information and weighted sum in group g's centre
        info, mean = stats(idx)
        s = previous[int(idx[0])].get(g, 0.0)
        return s * info, s * info * mean

    groups = sorted({g for g, _ in events})
    own_centre = {g: stats(np.concatenate([r for h, r in events if h == g]))[1] for g in groups}
    total = {g: tuple(sum(x) for x in zip(*[part(r, g) for _, r in events])) for g in groups}
    out = {}
    for g_own, idx in events:
        info, mean = stats(idx)
        # the candidates: the groups nearest the event's own group (centres of the groups' own events)
        nearest = sorted(groups, key=lambda g: np.sum((own_centre[g] - own_centre[g_own]) ** 2))[:SOFT_NEIGHBOURS]
        scores = {}
        for g in nearest:
            own_info, own_sum = part(idx, g)
            c_info = total[g][0] - own_info
            if not c_info > 1e-12 * info:
                continue
            c = (total[g][1] - own_sum) / c_info
            v = 1 / info + 1 / c_info
            scores[g] = np.log(c_info) - np.sum((mean - c) ** 2) / (2 * v) - np.log(v)
        if g_own not in scores:
            post = {g_own: 1.0}
        else:
            top = max(scores.values())
            post = {g: np.exp(s - top) for g, s in scores.items()}
            norm = sum(post.values())
            post = {g: p / norm for g, p in post.items() if p / norm >= SOFT_MIN_RESPONSIBILITY}
            norm = sum(post.values())
            post = {g: p / norm for g, p in post.items()}
        for i in idx:
            out[int(i)] = post
    return out


def test_shares_equal_the_mixture_posterior_by_definition():
    rng = np.random.default_rng(4)
    sites = rng.uniform(0, 60, size=(12, 2))  # dense: sites a few precisions apart
    spec = []
    frame = 0
    for k in range(80):
        s = int(rng.integers(12))
        n = int(rng.integers(1, 7))
        spec.append((s, 0.0, 0.0, frame, n))
        frame += n + int(rng.integers(2, 5))
    pos, w, group, frames = _events(spec)
    pos = sites[group] + rng.normal(0, SIGMA_NM, size=pos.shape)
    w = w * rng.uniform(0.5, 2.0, size=len(w))  # precisions vary
    group = np.where(rng.random(len(group)) < 0.05, -1, group)  # a few ungrouped localizations
    soft = soft_site_rows(pos, w, group, frames)
    got = _shares(soft, len(pos))
    want = _by_definition(pos, w, group, frames)
    assert {i for i, s in got.items() if s} == set(want)
    for i, post in want.items():
        assert got[i].keys() == post.keys()
        np.testing.assert_allclose([got[i][g] for g in post], list(post.values()), rtol=1e-9, atol=1e-12)
    assert any(len(p) > 1 for p in want.values())  # the case shares events
    # the next assignment: centres weighted by these shares (an EM step)
    again = _shares(soft_site_rows(pos, w, group, frames, steps=2), len(pos))
    want_again = _by_definition(pos, w, group, frames, previous=got)
    for i, post in want_again.items():
        assert again[i].keys() == post.keys()
        np.testing.assert_allclose([again[i][g] for g in post], list(post.values()), rtol=1e-9, atol=1e-12)
    assert want_again != want  # the centres moved


def test_rows_come_in_the_order_of_the_localizations():
    """The solve reads positions, frames and weights at the rows: in the localizations' own order (the table's,
    by frame) rather than by event, so those reads run forward through memory.  Here two groups' events
    interleave in frame order and an event between them is shared."""
    pos, w, group, frame = _events([(0, -6, 0, 0, 5), (1, 6, 0, 2, 5), (0, 0, 0, 10, 5)])
    order = np.argsort(frame, kind="stable")  # the table by frame: events of both groups interleave
    pos, w, group, frame = pos[order], w[order], group[order], frame[order]
    soft = soft_site_rows(pos, w, group, frame)
    assert np.all(np.diff(soft.rows) >= 0)
    assert set(soft.rows.tolist()) == set(range(len(pos)))
    shared = [i for i in range(len(pos)) if np.count_nonzero(soft.rows == i) > 1]
    assert shared  # the case shares the border event among both groups
    for i in range(len(pos)):
        np.testing.assert_allclose(soft.share[soft.rows == i].sum(), 1.0, rtol=1e-12)
