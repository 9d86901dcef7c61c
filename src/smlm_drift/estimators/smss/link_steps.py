"""Consecutive-frame links as measurements of the drift step between single-frame bins (smss-bayes).

A link ``i -> j`` from frame ``k`` to ``k + 1`` (the same molecule in both) has displacement
``d = D(k+1) - D(k) + e_j - e_i`` with localization errors of variance ``sigma^2`` each: a Gaussian
measurement of the step with information ``I = 1 / (2 sigma^2)`` per axis.  Part of it repeats what the
two localizations' emissions already say, so it is down-weighted:

- on a line-like structure under the oriented density (:mod:`~smlm_drift.estimators.smss.oriented_density`)
  the emissions measure the drift across the structure only, so the component along it is new and counts
  fully, the component across it at ``1 / LINK_ACROSS_FACTOR``;
- elsewhere both components count at ``1 / LINK_WEIGHT_FACTOR``.

Measured on the thesis preset (one smoother pass with the true step and the true-drift-corrected
density, oriented): both components at half weight 3.070 nm, along full / across a quarter 3.048 nm,
along only 3.057 nm.

The links of a frame pair sum to a 2D Gaussian potential on the step, ``exp(-s^T I s / 2 + h^T s)``.
The forward–backward recursion is separable per axis, so the cross term ``I_xy s_x s_y`` is linearised
at the current estimate of the step (the states' centres): at the EM fixed point the per-axis means
equal the joint ones.


References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np

__all__ = ["LinkInformation", "link_information", "linked_fraction", "step_potentials"]

#: Off line-like structures (or with the isotropic density) both components of a link count at this
#: fraction's inverse: across a structure a link repeats its localizations' emissions.
LINK_WEIGHT_FACTOR = 2.0
#: On a line-like structure the component across it counts at this fraction's inverse (along: fully).
LINK_ACROSS_FACTOR = 4.0

#: Per frame pair ``k -> k+1``: information matrix entries (xx, yy, xy) and information vector (x, y),
#: px^-2 and px^-1, each of shape (n_pairs,).
LinkInformation = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def link_information(positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *, first_frame: int,
                     n_pairs: int, sigma_nm: float, grid_nm: float,
                     directions: np.ndarray | None = None) -> LinkInformation:
    """Sum the links' Gaussian step measurements per frame pair.

    Parameters
    ----------
    positions_nm : (n, 2) array
        Localization positions (x, y), nm.
    frames : (n,) int array
    links : (m, 2) int array
        Consecutive-frame links ``(i, j)``, ``frames[j] = frames[i] + 1``.
    first_frame, n_pairs : int
        Frame pair ``k`` is ``first_frame + k -> first_frame + k + 1``.
    sigma_nm : float
        Localization precision.
    grid_nm : float
        Pixel the steps are measured in.
    directions : (m, 2) array, optional
        Unit vector (x, y) of the structure at each link; NaN rows (or ``None`` for all) where there is
        no line-like structure.
    """
    i, j = links[:, 0], links[:, 1]
    d = (positions_nm[j] - positions_nm[i]) / grid_nm
    full = grid_nm**2 / (2 * sigma_nm**2)
    if directions is None:
        directions = np.full((len(links), 2), np.nan)
    oriented = np.isfinite(directions[:, 0])
    ex = np.where(oriented, directions[:, 0], 1.0)
    ey = np.where(oriented, directions[:, 1], 0.0)
    along = np.where(oriented, full, full / LINK_WEIGHT_FACTOR)
    across = np.where(oriented, full / LINK_ACROSS_FACTOR, full / LINK_WEIGHT_FACTOR)
    ixx = along * ex * ex + across * ey * ey
    iyy = along * ey * ey + across * ex * ex
    ixy = (along - across) * ex * ey
    pair = frames[i] - first_frame

    def per_pair(weights):
        return np.bincount(pair, weights=weights, minlength=n_pairs)[:n_pairs]

    return (per_pair(ixx), per_pair(iyy), per_pair(ixy), per_pair(ixx * d[:, 0] + ixy * d[:, 1]),
            per_pair(ixy * d[:, 0] + iyy * d[:, 1]))


def step_potentials(info: LinkInformation | None, sigma_px: np.ndarray, n_bins: int,
                    current_step_px: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std per axis (px, shape (n_bins - 1, 2)) of the Gaussian transition of each step: the
    random-walk prior ``N(0, sigma^2)`` times the links' measurement, its cross term linearised at
    `current_step_px` ((n_bins - 1, 2), px; zero when not given)."""
    q = np.asarray(sigma_px, float) ** 2
    rows = max(n_bins - 1, 1)
    if info is None:
        return np.zeros((rows, 2)), np.tile(np.sqrt(q), (rows, 1))
    ixx, iyy, ixy, hx, hy = info
    s = np.zeros((rows, 2)) if current_step_px is None else current_step_px
    px = 1 / q[0] + ixx
    py = 1 / q[1] + iyy
    mu = np.column_stack([(hx - ixy * s[:, 1]) / px, (hy - ixy * s[:, 0]) / py])
    return mu, np.sqrt(np.column_stack([1 / px, 1 / py]))


def linked_fraction(info: LinkInformation) -> float:
    """Fraction of frame pairs with at least one link."""
    return float(np.mean((info[0] + info[1]) > 0))
