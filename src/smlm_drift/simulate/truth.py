"""Ground truth of a simulation, and scoring of links against it.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from smlm_drift.drift import DriftResult

__all__ = ["SimulationTruth", "LinkScore", "score_links"]


@dataclass(frozen=True, eq=False)
class SimulationTruth:
    """What the simulator knows and an estimator must not see.

    Attributes
    ----------
    drift : DriftResult
        True drift of every frame (``method="truth"``), ``d(0) = 0``.
    sites_nm : ndarray of shape (n_sites, n_axes)
        Binding-site positions in nm (before drift).
    site : ndarray of int, shape (n_locs,)
        Site that produced each localization (row of `sites_nm`).
    event : ndarray of int, shape (n_locs,)
        Binding event (one continuous on-period) of each localization.
    parameters : Mapping
        The simulation parameters.
    """

    drift: DriftResult
    sites_nm: np.ndarray
    site: np.ndarray
    event: np.ndarray
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LinkScore:
    """Links scored against the truth: a link is correct when both ends come from the same site."""

    n_links: int
    n_correct: int
    n_incorrect: int

    @property
    def fraction_correct(self) -> float:
        return self.n_correct / self.n_links if self.n_links else float("nan")

    @property
    def jaccard_index(self) -> float:
        """The thesis's "Jaccard index" (§5-4): correct links per incorrect link (inf when none is wrong)."""
        return self.n_correct / self.n_incorrect if self.n_incorrect else float("inf")


def score_links(pairs: npt.ArrayLike, truth: SimulationTruth) -> LinkScore:
    """Count correct and incorrect links.

    Parameters
    ----------
    pairs : array_like of int, shape (n_links, 2)
        Row indices into the localization table of the two ends of each link.
    truth : SimulationTruth
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= len(truth.site)):
        raise ValueError(f"link indices must be within 0..{len(truth.site) - 1}")
    same = truth.site[pairs[:, 0]] == truth.site[pairs[:, 1]]
    n_correct = int(np.count_nonzero(same))
    return LinkScore(n_links=len(pairs), n_correct=n_correct, n_incorrect=len(pairs) - n_correct)
