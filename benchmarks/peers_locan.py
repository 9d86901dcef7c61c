"""Adapter for locan's image cross-correlation drift (``locan.Drift(method="cc")``), a benchmark-only peer.

locan splits the table into chunks of ``chunk_size`` *localizations* (not frames), renders each chunk and
registers it onto the first one (``target="first"``) by image cross-correlation with pixels of
``bin_size`` (nm).  Each chunk gives one ``Transformation(matrix, offset)`` that maps the chunk onto the
first; the drift of the chunk (our convention: what is subtracted from the positions) is therefore
``-offset``, placed at the chunk's mean frame and interpolated linearly between chunks (held at the ends).
The sign is checked on an injected drift by ``benchmarks/check_peer_conventions.py``
(``../shared/docs/PEERS.md`` describes the call).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from smlm_drift import DriftResult, LocalizationTable

#: Chunk lengths tried, in frames' worth of localizations (locan counts localizations).
CHUNK_FRAMES = (250, 500, 1000)


def available() -> bool:
    try:
        import locan  # noqa: F401
    except Exception:  # noqa: BLE001 - any import failure means the peer is not usable here
        return False
    return True


def locan_cc(locs: LocalizationTable, *, chunk_frames: int, bin_size_nm: float = 10.0) -> DriftResult:
    """locan's cross-correlation drift with chunks of about `chunk_frames` frames of localizations."""
    import locan

    order = np.argsort(locs.frame, kind="stable")
    frame = locs.frame[order]
    df = pd.DataFrame({"position_x": locs.x_nm[order], "position_y": locs.y_nm[order], "frame": frame})
    per_frame = len(locs) / max(locs.frame_count, 1)
    chunk_size = max(int(round(per_frame * chunk_frames)), 10)
    start = time.perf_counter()
    data = locan.LocData.from_dataframe(dataframe=df)
    drift = locan.Drift(chunk_size=chunk_size, target="first", method="cc",
                        kwargs_register={"bin_size": bin_size_nm}).compute(data)
    seconds = time.perf_counter() - start
    # chunk k holds the sorted rows [k * chunk_size, (k + 1) * chunk_size); locan keeps a short last chunk,
    # whose registration is noise when it holds a few rows: chunks under half the size are left out (as a
    # user reading locan's result would)
    n_chunks = len(drift.transformations)
    sizes = np.array([len(frame[k * chunk_size:(k + 1) * chunk_size]) for k in range(n_chunks)])
    keep = sizes >= chunk_size / 2
    centres = np.array([frame[k * chunk_size:(k + 1) * chunk_size].mean() for k in range(n_chunks)])[keep]
    offsets = np.array([np.asarray(t.offset, dtype=float)[:2] for t in drift.transformations])[keep]
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    d = np.column_stack([np.interp(frames, centres, -offsets[:, j]) for j in range(2)])
    return DriftResult(frames=frames, drift_nm=d - d[0], axes=("x", "y"), std_nm=None, method="locan-cc",
                       parameters={"chunk_size": chunk_size, "chunk_frames": chunk_frames, "bin_size_nm": bin_size_nm},
                       seconds=seconds, frame_origin=locs.frame_origin)
