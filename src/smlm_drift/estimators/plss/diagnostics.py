"""What the position-linking estimators computed on the way to the drift."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smlm_drift.drift import Diagnostics

__all__ = ["PlssDiagnostics"]


@dataclass(frozen=True, eq=False)
class PlssDiagnostics(Diagnostics):
    """Diagnostics of ``plss`` and ``plss-tracks``.

    Attributes
    ----------
    links : ndarray of int, shape (n_links, 2), optional
        ``plss``: row indices ``(i, j)`` of the consecutive-frame links (the viewer draws them).
    links_kept : ndarray of bool, shape (n_links,), optional
        ``plss``: whether each link was used (False: rejected as a wrong link).
    links_per_frame : ndarray of int, shape (n_frames - 1,), optional
        ``plss``: links used per frame pair.
    identified : dict, optional
        ``plss``: per axis, the identified ``A``, ``K``, ``Q``, the variance of one link displacement
        ``R_link`` and the innovation variance (nm^2).
    groups : ndarray of int, shape (n_locs,), optional
        ``plss-tracks``: group (track or binding site) of each localization, -1 for ungrouped.
    n_groups : int
        ``plss-tracks``: groups used.
    grouped_fraction : float
        ``plss-tracks``: fraction of the localizations in a group.
    rounds : int
        ``plss-tracks``: rounds of grouping and estimation run.
    drift_change_nm : list of float
        ``plss-tracks``: RMS change of the drift at each round.
    """

    links: np.ndarray | None = None
    links_kept: np.ndarray | None = None
    links_per_frame: np.ndarray | None = None
    identified: dict | None = None
    groups: np.ndarray | None = None
    n_groups: int = 0
    grouped_fraction: float = 0.0
    rounds: int = 0
    drift_change_nm: list[float] = field(default_factory=list)
