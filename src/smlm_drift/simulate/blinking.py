"""Blinking: which site is on in which frame.

Binding events start at a constant rate; each lasts a geometric number of
frames with mean ``on_time_frames`` and gives one localization per frame it is on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Blinks", "blink"]


@dataclass(frozen=True, eq=False)
class Blinks:
    """Localization events: frame, site and binding event of each localization (all shape (n_locs,))."""

    frame: np.ndarray
    site: np.ndarray
    event: np.ndarray


def blink(
    *,
    n_sites: int,
    n_frames: int,
    locs_per_frame: float,
    on_time_frames: float,
    rng: np.random.Generator,
) -> Blinks:
    """Draw binding events for `n_sites` sites over `n_frames` frames.

    Events start uniformly in time (also before frame 0, so the first frames
    are as dense as the rest) at ``locs_per_frame / on_time_frames`` per frame,
    at a uniformly chosen site, and last ``Geometric(1 / on_time_frames)``
    frames.  The mean number of localizations per frame is `locs_per_frame`;
    frames where nothing happens to be on stay empty.  Fully vectorised:
    memory and time are linear in the number of localizations.
    """
    if not (locs_per_frame > 0):
        raise ValueError(f"locs_per_frame must be > 0, got {locs_per_frame}")
    if not (on_time_frames >= 1):
        raise ValueError(f"on_time_frames must be >= 1 (one frame is the shortest event), got {on_time_frames}")
    if n_sites < 1:
        raise ValueError(f"the structure has no binding sites (n_sites={n_sites})")
    burn_in = int(np.ceil(10 * on_time_frames))
    span = n_frames + burn_in
    n_events = rng.poisson(locs_per_frame / on_time_frames * span)
    start = rng.integers(-burn_in, n_frames, n_events)
    duration = rng.geometric(1.0 / on_time_frames, n_events)
    end = np.minimum(start + duration, n_frames)
    start = np.maximum(start, 0)
    length = np.clip(end - start, 0, None)
    keep = length > 0
    start, length = start[keep], length[keep]
    event = np.repeat(np.arange(len(start)), length)
    offset = np.arange(len(event)) - np.repeat(np.cumsum(length) - length, length)
    frame = np.repeat(start, length) + offset
    site_of_event = rng.integers(0, n_sites, len(start))
    order = np.argsort(frame, kind="stable")
    return Blinks(frame=frame[order], site=site_of_event[event][order], event=event[order])
