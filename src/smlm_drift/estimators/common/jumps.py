"""Stage bumps: frames at which the drift jumps by more than the link radius, and the jump's size.

A jump of the stage between two frames displaces every consecutive-frame link across it by the jump, or
breaks them all when the jump is longer than the link radius, while the frame pairs before and after keep
their usual links.  :func:`link_break_frames` finds frame pairs with far fewer links than their neighbours,
:func:`displaced_link_frames` frame pairs whose mean link displacement stands out from their neighbours';
:func:`jump_vector_nm` measures the jump there as the most frequent displacement between the
localizations of the frames before and those of the frames after (sites seen on both sides move together,
chance pairs spread over the search area).  plss-tracks adds the jumps to its first pass before it groups
localizations into sites (a site split by a jump shows no jump at all) and frees the prior's step there;
smss-bayes takes them out of the localizations before its smoother and adds them back to its trace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smlm_drift.estimators.common.linking import (
    default_link_radius_nm,
    mean_link_displacement,
    resolved_step_variance_nm2,
)

__all__ = ["StageJump", "jump_steps_nm", "link_break_frames", "displaced_link_frames", "jump_vector_nm", "stage_jumps",
           "BREAK_LINK_FRACTION", "MIN_EXPECTED_LINKS", "DISPLACEMENT_SIGNIFICANCE", "JUMP_WINDOW_FRAMES",
           "MIN_JUMP_PAIRS", "JUMP_PEAK_RATIO", "JUMP_DOMINANCE", "MIN_JUMP_SIGMAS", "JUMP_SEARCH_NM",
           "stage_bumps_text", "stage_bumps_parameters", "bump_frame_indices", "bump_vectors_nm", "RowsByKey"]

#: A frame pair is a link break when it has at most this fraction of the links its neighbours predict ...
BREAK_LINK_FRACTION = 0.2
#: ... and those predict at least this many (fewer: too sparse to tell a break from chance).
MIN_EXPECTED_LINKS = 10.0
#: A frame pair's mean link displacement is a jump's from this many standard deviations off its neighbours'
#: (the larger of its own error and the neighbours' robust spread: fast drift has large steps everywhere).
DISPLACEMENT_SIGNIFICANCE = 5.0
#: Jumps up to this size (nm) are looked for where no link crosses them.
JUMP_SEARCH_NM = 300.0
#: A jump counts from this many localization errors (shorter ones the smoother's prior follows).
MIN_JUMP_SIGMAS = 3.0
#: Frame pairs on each side whose displacements give the neighbours' median and spread.
_DISPLACEMENT_NEIGHBOURS = 25
#: With at least this many links across a candidate pair, the jump is searched within
#: ``LINKED_SEARCH_SIGMAS`` localization errors of their mean displacement (else within the search radius).
MIN_LINKS_ACROSS = 3
LINKED_SEARCH_SIGMAS = 6.0
#: Drift step per frame (nm) of the link radius whose links measure the random walk's motion.
WALK_LINK_STEP_NM = 5.0
#: Frames on each side of a break whose localizations measure the jump.
JUMP_WINDOW_FRAMES = 20
#: The jump's displacement peak holds at least this many localization pairs ...
MIN_JUMP_PAIRS = 20
#: ... and this many times the pairs at zero displacement (no jump: the peak is at 0) ...
JUMP_PEAK_RATIO = 1.5
#: ... and its bin this many times any bin more than two bins away (sites of a half of the data, or sparse
#: ones, can put a chance peak of cluster-to-cluster pairs above the jump's).
JUMP_DOMINANCE = 2.0
#: Neighbouring frame pairs whose links predict a pair's count (on each side).
_NEIGHBOURS = 5


@dataclass(frozen=True)
class StageJump:
    """A jump of the drift between frame index ``frame - 1`` and ``frame`` by ``vector_nm`` (x, y)."""

    frame: int
    vector_nm: tuple[float, float]
    n_pairs: int


def link_break_frames(frame_index: np.ndarray, links: np.ndarray, *, n_frames: int) -> np.ndarray:
    """Frame indices ``k`` (the first frame after a break) whose pair ``(k - 1, k)`` has at most
    ``BREAK_LINK_FRACTION`` of the links the ``_NEIGHBOURS`` pairs on each side predict, scaled by the
    localizations of the two frames, when that prediction is at least ``MIN_EXPECTED_LINKS``.

    Parameters
    ----------
    frame_index : ndarray of int, shape (n,)
        Frame of each localization, ``0 .. n_frames - 1``.
    links : ndarray of int, shape (n_links, 2)
        Consecutive-frame links ``(i, j)``, ``frame_index[j] == frame_index[i] + 1``.
    """
    if n_frames < 2 * _NEIGHBOURS + 2 or len(links) == 0:
        return np.empty(0, np.int64)
    counts = np.bincount(frame_index, minlength=n_frames).astype(float)
    observed = np.bincount(frame_index[links[:, 0]], minlength=n_frames)[: n_frames - 1].astype(float)
    possible = np.minimum(counts[:-1], counts[1:])  # links pair (k, k + 1) can have at most
    kernel = np.ones(2 * _NEIGHBOURS + 1)
    kernel[_NEIGHBOURS] = 0.0  # the neighbours only, not the pair itself
    rate = np.convolve(observed, kernel, mode="same") / np.maximum(np.convolve(possible, kernel, mode="same"), 1e-12)
    expected = rate * possible
    pair = np.flatnonzero((expected >= MIN_EXPECTED_LINKS) & (observed <= BREAK_LINK_FRACTION * expected))
    return pair + 1


def displaced_link_frames(positions_nm: np.ndarray, frame_index: np.ndarray, links: np.ndarray, *, n_frames: int,
                          sigma_nm: float) -> np.ndarray:
    """Frame indices ``k`` whose pair ``(k - 1, k)`` has a mean link displacement ``y`` (either axis) more
    than ``DISPLACEMENT_SIGNIFICANCE`` deviations from the median of the ``_DISPLACEMENT_NEIGHBOURS`` pairs
    on each side, a deviation being the larger of ``y``'s own error ``sqrt(2 / m) sigma`` (``m`` links) and
    the neighbours' robust spread."""
    from scipy.ndimage import median_filter

    if n_frames < 2 * _DISPLACEMENT_NEIGHBOURS + 2 or len(links) == 0:
        return np.empty(0, np.int64)
    # the mean displacement per pair in one compiled pass (the same sums, in link order, as bincounts of the
    # gathered displacements: on 9 M localizations this function took 0.12 s instead of 0.65 s); 0 where a
    # pair has no link
    mean, counts = mean_link_displacement(positions_nm[:, :2], frame_index, links, first_frame=0, n_pairs=n_frames - 1)
    m = counts.astype(float)
    seen = m > 0
    mean[~seen] = 0.0
    size = 2 * _DISPLACEMENT_NEIGHBOURS + 1
    error = np.sqrt(2.0 / np.maximum(m, 1)) * sigma_nm
    squared = np.zeros(n_frames - 1)  # squared distance from the neighbours, in deviations, summed over x, y
    for axis in range(2):
        y = mean[:, axis]
        filled = np.interp(np.arange(len(y)), np.flatnonzero(seen), y[seen]) if seen.any() else y
        centre = median_filter(filled, size=size, mode="nearest")
        spread = 1.4826 * median_filter(np.abs(filled - centre), size=size, mode="nearest")
        squared += ((y - centre) / np.maximum(error, spread)) ** 2
    out = seen & (squared > DISPLACEMENT_SIGNIFICANCE**2)
    return np.flatnonzero(out) + 1


class RowsByKey:
    """The rows whose integer key lies in ``[lo, hi)``, in increasing row order (what a boolean mask over the
    key gives), by binary search: on 9 M localizations a mask costs ~0.05 s per query, a search nothing.
    A key that is not sorted (tables not in frame order) is sorted once, stably."""

    def __init__(self, key: np.ndarray) -> None:
        key = np.asarray(key)
        self.in_order = bool(np.all(key[1:] >= key[:-1]))
        self.order = None if self.in_order else np.argsort(key, kind="stable")
        self.keys = key if self.in_order else key[self.order]

    def rows(self, lo: int, hi: int) -> slice | np.ndarray:
        a, b = (int(v) for v in np.searchsorted(self.keys, [lo, hi]))
        return slice(a, b) if self.in_order else np.sort(self.order[a:b])


def jump_vector_nm(positions_nm: np.ndarray, frame_index: np.ndarray, frame: int, *, search_nm: float,
                   bin_nm: float, centre_nm: np.ndarray | None = None,
                   frame_rows: RowsByKey | None = None) -> tuple[np.ndarray, int] | None:
    """The jump into `frame`: the peak of the displacements from the localizations of the
    ``JUMP_WINDOW_FRAMES`` frames before to those of the frames from `frame` on, within `search_nm` of
    `centre_nm` (default 0; histogram bins of `bin_nm`, refined by the mean displacement within one bin of
    the peak).  None when the peak holds fewer than ``MIN_JUMP_PAIRS`` pairs or less than
    ``JUMP_PEAK_RATIO`` times the pairs near zero displacement, or, searched around 0, when its bin holds
    less than ``JUMP_DOMINANCE`` times any bin more than two bins away.  Returns the vector (x, y) nm and
    the pairs at the peak.  `frame_rows`: ``RowsByKey(frame_index)``, when made already (for several jumps)."""
    from scipy.spatial import cKDTree

    if frame_rows is not None:
        before = positions_nm[frame_rows.rows(frame - JUMP_WINDOW_FRAMES, frame), :2]
        after = positions_nm[frame_rows.rows(frame, frame + JUMP_WINDOW_FRAMES), :2]
    else:
        before = positions_nm[(frame_index >= frame - JUMP_WINDOW_FRAMES) & (frame_index < frame), :2]
        after = positions_nm[(frame_index >= frame) & (frame_index < frame + JUMP_WINDOW_FRAMES), :2]
    if len(before) < MIN_JUMP_PAIRS or len(after) < MIN_JUMP_PAIRS:
        return None
    centre = np.zeros(2) if centre_nm is None else np.asarray(centre_nm, dtype=float)
    pairs = cKDTree(before + centre).query_ball_tree(cKDTree(after), r=search_nm)
    i = np.repeat(np.arange(len(before)), [len(p) for p in pairs])
    j = np.fromiter((k for p in pairs for k in p), dtype=np.int64, count=len(i))
    if len(i) == 0:
        return None
    shift = after[j] - before[i]
    edges_x = centre[0] + np.arange(-search_nm, search_nm + bin_nm, bin_nm)
    edges_y = centre[1] + np.arange(-search_nm, search_nm + bin_nm, bin_nm)
    hist, _, _ = np.histogram2d(shift[:, 0], shift[:, 1], bins=(edges_x, edges_y))
    px, py = np.unravel_index(int(np.argmax(hist)), hist.shape)
    peak = np.array([(edges_x[px] + edges_x[px + 1]) / 2, (edges_y[py] + edges_y[py + 1]) / 2])
    if centre_nm is None:
        rest = hist.copy()
        rest[max(px - 2, 0):px + 3, max(py - 2, 0):py + 3] = 0
        if hist[px, py] < JUMP_DOMINANCE * rest.max():  # another displacement as frequent: no single jump
            return None
    near = np.linalg.norm(shift - peak, axis=1) <= bin_nm
    at_zero = int(np.count_nonzero(np.linalg.norm(shift, axis=1) <= bin_nm))
    if near.sum() < MIN_JUMP_PAIRS or near.sum() < JUMP_PEAK_RATIO * max(at_zero, 1):
        return None
    return shift[near].mean(axis=0), int(near.sum())


def stage_jumps(positions_nm: np.ndarray, frame_index: np.ndarray, links: np.ndarray, *, n_frames: int,
                sigma_nm: float, search_nm: float = JUMP_SEARCH_NM,
                at_frames: npt.ArrayLike | None = None,
                near_nm: dict[int, tuple[float, float]] | None = None) -> list[StageJump]:
    """The jumps at the link breaks (:func:`link_break_frames`) and displaced links
    (:func:`displaced_link_frames`) that measure (:func:`jump_vector_nm`, bins of 2 `sigma_nm`) at least
    ``MIN_JUMP_SIGMAS`` `sigma_nm` and as many standard deviations of a random walk's motion between the
    two windows (the links' per-frame step variance ``q``, over ``JUMP_WINDOW_FRAMES`` frames and two axes,
    when ``q`` is resolved); `positions_nm` are uncorrected (a first pass spreads a jump over its
    segment, so corrected positions show only part of it), `links` consecutive-frame links.

    `at_frames` (frame indices): jumps known to be there, measured without the tests of their existence
    (the halves of a split measure the full data's jumps: half the links miss some of them).  The mean
    displacement of at least ``MIN_LINKS_ACROSS`` links across (of one, for a known jump) measures a jump,
    confirmed by the peak of the windows' displacements when searched; without them the peak does, for a
    known jump with a vector in `near_nm` (frame index -> (x, y) nm: the full data's, for a half) the peak
    within ``LINKED_SEARCH_SIGMAS`` `sigma_nm` of that vector first.  A jump longer than the link radius has
    no link across; searched over ``±search_nm``, half the data's peak can be a chance shift between
    clusters (a 115 nm jump: 108 pairs at a chance shift against 81 at the jump)."""
    if at_frames is not None:
        pair = RowsByKey(frame_index[links[:, 0]])  # the links across each frame pair
        frame_rows = RowsByKey(frame_index)  # the localizations of each frame
        known = np.unique(np.asarray(at_frames, dtype=np.int64))
        near_nm = near_nm or {}
        return [j for frame in known[(known >= 1) & (known < n_frames)]
                if (j := _measured_jump(positions_nm, frame_index, links[pair.rows(frame - 1, frame)], int(frame),
                                        sigma_nm=sigma_nm, search_nm=search_nm, confirm=False,
                                        frame_rows=frame_rows, near_nm=near_nm.get(int(frame)))) is not None]
    candidates = np.union1d(link_break_frames(frame_index, links, n_frames=n_frames),
                            displaced_link_frames(positions_nm, frame_index, links, n_frames=n_frames, sigma_nm=sigma_nm))
    if len(candidates) == 0:
        return []
    # a random-walk drift moves the sites between the two windows too: a jump must beat that motion
    # measured on the links within the default radius: the long ones of a wide radius are often wrong
    # (along filaments) and would make a smooth drift look like a fast walk
    # per axis (a gather of (n, 2) rows from the column-major positions is several times slower); the same
    # sum of squares as np.linalg.norm(..., axis=1)
    dx = positions_nm[links[:, 1], 0] - positions_nm[links[:, 0], 0]
    dy = positions_nm[links[:, 1], 1] - positions_nm[links[:, 0], 1]
    length = np.sqrt(dx * dx + dy * dy)
    del dx, dy
    short = np.compress(length <= default_link_radius_nm(sigma_nm=sigma_nm, step_nm=WALK_LINK_STEP_NM), links, axis=0)
    q = resolved_step_variance_nm2(positions_nm[:, :2], frame_index, short, sigma_nm=sigma_nm, first_frame=0,
                                   n_pairs=n_frames - 1, exclude_pairs=candidates - 1)
    walk = MIN_JUMP_SIGMAS * np.sqrt(2.0 * q * JUMP_WINDOW_FRAMES)
    shortest = max(MIN_JUMP_SIGMAS * sigma_nm, walk)
    # made only when there are candidates to measure (a table not in frame order is sorted for them)
    pair, frame_rows = RowsByKey(frame_index[links[:, 0]]), RowsByKey(frame_index)
    out: list[StageJump] = []
    for frame in candidates:
        if out and frame - out[-1].frame <= 1:  # one jump seen by two adjacent pairs
            continue
        found = _measured_jump(positions_nm, frame_index, links[pair.rows(frame - 1, frame)], int(frame),
                               sigma_nm=sigma_nm, search_nm=search_nm, confirm=True, frame_rows=frame_rows)
        if found is not None and np.hypot(*found.vector_nm) >= shortest:
            out.append(found)
    return out


def _measured_jump(positions_nm: np.ndarray, frame_index: np.ndarray, across: np.ndarray, frame: int, *,
                   sigma_nm: float, search_nm: float, confirm: bool, frame_rows: RowsByKey,
                   near_nm: tuple[float, float] | None = None) -> StageJump | None:
    """The jump into `frame` from the links `across` it (their mean displacement, when at least
    ``MIN_LINKS_ACROSS``, or one for a known jump; with `confirm`, only where the windows' displacement
    peak lies within ``LINKED_SEARCH_SIGMAS`` `sigma_nm` of it), else the peak within `search_nm`; None:
    not measured."""
    if len(across) >= (MIN_LINKS_ACROSS if confirm else 1):
        centre = np.mean(positions_nm[across[:, 1], :2] - positions_nm[across[:, 0], :2], axis=0)
        found = jump_vector_nm(positions_nm, frame_index, frame, search_nm=LINKED_SEARCH_SIGMAS * sigma_nm,
                               bin_nm=2.0 * sigma_nm, centre_nm=centre, frame_rows=frame_rows)
        if found is None and confirm:
            return None
        # the peak confirms a jump; the links measure it closer than its bins
        return StageJump(frame=frame, vector_nm=(float(centre[0]), float(centre[1])),
                         n_pairs=0 if found is None else found[1])
    found = None
    if near_nm is not None:  # a known jump's vector: its peak there, not a chance one further away
        found = jump_vector_nm(positions_nm, frame_index, frame, search_nm=LINKED_SEARCH_SIGMAS * sigma_nm,
                               bin_nm=2.0 * sigma_nm, centre_nm=np.asarray(near_nm, dtype=float),
                               frame_rows=frame_rows)
    if found is None:
        found = jump_vector_nm(positions_nm, frame_index, frame, search_nm=search_nm, bin_nm=2.0 * sigma_nm,
                               frame_rows=frame_rows)
    if found is None:
        return None
    return StageJump(frame=frame, vector_nm=(float(found[0][0]), float(found[0][1])), n_pairs=found[1])


def jump_steps_nm(jumps: list[StageJump], n_frames: int) -> np.ndarray:
    """The drift the `jumps` add, shape (n_frames, 2) nm: each jump's vector from its frame index on."""
    step = np.zeros((n_frames, 2))
    for j in jumps:
        step[j.frame:] += j.vector_nm
    return step


def _is_frame(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _bump_entries(stage_bump_frames) -> list[tuple[int, tuple[float, float] | None]]:
    """``(frame, vector or None)`` of every entry of the option ``stage_bump_frames``: a whole frame number,
    or a mapping with ``"frame"`` and optionally ``"vector_nm"`` (x, y), as a result's
    ``parameters["stage_bumps"]`` lists them; ``ValueError`` naming the option for anything else."""
    entries = []
    for v in (stage_bump_frames if isinstance(stage_bump_frames, (list, tuple, np.ndarray)) else [stage_bump_frames]):
        vector = v.get("vector_nm") if isinstance(v, dict) else None
        frame = v.get("frame") if isinstance(v, dict) else v
        ok = _is_frame(frame) and (vector is None or (np.shape(vector) == (2,) and np.all(np.isfinite(vector))))
        if not ok:
            raise ValueError(f"stage_bump_frames must be a sequence of whole frame numbers (the data's 0-based "
                             f"frames) or of a result's stage_bumps entries ({{'frame': ..., 'vector_nm': [x, y]}}), "
                             f"got {stage_bump_frames!r}; pass e.g. [1305], [] for no bumps, or None to find them")
        entries.append((int(frame), None if vector is None else (float(vector[0]), float(vector[1]))))
    return entries


def bump_frame_indices(stage_bump_frames, *, first_frame: int) -> np.ndarray | None:
    """The option ``stage_bump_frames`` (frames in the data's numbering, or entries of a result's
    ``parameters["stage_bumps"]``; or None) as frame indices from `first_frame`; ``ValueError`` naming the
    option for anything else."""
    if stage_bump_frames is None:
        return None
    return np.array([f for f, _ in _bump_entries(stage_bump_frames)], dtype=np.int64) - int(first_frame)


def bump_vectors_nm(stage_bump_frames, *, first_frame: int) -> dict[int, tuple[float, float]]:
    """The jump vectors (x, y nm) the option ``stage_bump_frames`` gives, by frame index from `first_frame`
    (entries with a ``"vector_nm"``: a known jump is measured near it when no link crosses it)."""
    if stage_bump_frames is None:
        return {}
    return {f - int(first_frame): v for f, v in _bump_entries(stage_bump_frames) if v is not None}


def stage_bumps_parameters(jumps: list[StageJump], frames: np.ndarray) -> list[dict]:
    """A result's ``parameters["stage_bumps"]``: per jump its frame (the data's numbering, from `frames`,
    the result's frames), size and vector (nm); entries the option ``stage_bump_frames`` accepts back."""
    return [{"frame": int(frames[j.frame]), "size_nm": float(np.hypot(*j.vector_nm)),
             "vector_nm": [float(v) for v in j.vector_nm]} for j in jumps]


def stage_bumps_text(parameters: dict, *, frame_origin: int = 0) -> str | None:
    """``"stage bumps followed at frames 807 (42 nm), 1616 (28 nm)"`` from a result's
    ``parameters["stage_bumps"]`` (frames in the file's numbering: 0-based frame + `frame_origin`), or None
    when there are none."""
    bumps = parameters.get("stage_bumps") or []
    if not bumps:
        return None
    listed = ", ".join(f"{int(b['frame']) + int(frame_origin)} ({float(b['size_nm']):.0f} nm)" for b in bumps)
    return f"stage bump{'s' if len(bumps) > 1 else ''} followed at frame{'s' if len(bumps) > 1 else ''} {listed}"
