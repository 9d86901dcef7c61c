"""What makes real data harder than the clean simulation: background, stage bumps, beads.

:func:`add_confounders` takes a :class:`~smlm_drift.simulate.Simulation` and returns a new one with

- *background*: uniform false localizations (a fraction of the true ones) in random frames, site -1 in the
  truth (no structure behind them), one event each, the median localization error as their uncertainty;
- *stage bumps*: steps of ``bump_nm`` in random directions at random frames, added to the true drift and to
  every localization from that frame on;
- *beads*: fiducials that are on in every frame with a small error ``bead_sigma_nm``, new sites of their
  own, one event each.

Per-localization precision that varies (the ``uncertainty`` column says by how much) is
``simulate(..., sigma_spread=...)``; dense nanoclusters are ``simulate(structure="clusters",
sites_per_cluster=10, cluster_radius_nm=25)`` (sites closer than 3 sigma).
"""

from __future__ import annotations

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.simulate.simulator import Simulation
from smlm_drift.simulate.truth import SimulationTruth
from smlm_drift.table import LocalizationTable

__all__ = ["add_confounders", "bump_drift"]


def bump_drift(*, n_frames: int, n_bumps: int, bump_nm: float, rng: np.random.Generator) -> np.ndarray:
    """Steps of length `bump_nm` (nm, random direction in x-y) at `n_bumps` random frames, shape (n_frames, 2)."""
    out = np.zeros((n_frames, 2))
    for frame in rng.integers(1, max(n_frames, 2), int(n_bumps)):
        angle = rng.uniform(0, 2 * np.pi)
        out[frame:] += bump_nm * np.array([np.cos(angle), np.sin(angle)])
    return out


def add_confounders(
    sim: Simulation,
    *,
    background_fraction: float = 0.0,
    n_bumps: int = 0,
    bump_nm: float = 40.0,
    n_beads: int = 0,
    bead_sigma_nm: float = 2.0,
    rng: np.random.Generator | int | None = None,
) -> Simulation:
    """A copy of `sim` with background localizations, stage bumps and beads (see the module notes).

    Parameters
    ----------
    sim : Simulation
        A 2D simulation.
    background_fraction : float
        False localizations as a fraction of the true ones (0.15: 15 %).
    n_bumps : int
        Number of stage bumps (steps).
    bump_nm : float
        Length of each step (nm).
    n_beads : int
        Number of fiducial beads (on in every frame).
    bead_sigma_nm : float
        Localization error of a bead (nm per axis).
    rng : Generator or seed, optional

    Returns
    -------
    Simulation
        Rows sorted by frame; the truth's drift includes the bumps.
    """
    if background_fraction < 0 or n_bumps < 0 or n_beads < 0 or not bump_nm >= 0 or not bead_sigma_nm > 0:
        raise ValueError(f"background_fraction, n_bumps, n_beads, bump_nm must be >= 0 and bead_sigma_nm > 0; got "
                         f"{background_fraction}, {n_bumps}, {n_beads}, {bump_nm}, {bead_sigma_nm}")
    if sim.locs.has_z:
        raise ValueError("add_confounders handles 2D simulations only (three_d=False)")
    rng = np.random.default_rng(rng)
    locs, truth = sim.locs, sim.truth
    n_frames = truth.drift.n_frames
    drift = truth.drift.drift_nm + bump_drift(n_frames=n_frames, n_bumps=n_bumps, bump_nm=bump_nm, rng=rng)
    frame, xy = locs.frame, locs.positions_nm(("x", "y")) + (drift - truth.drift.drift_nm)[locs.frame]
    sigma = locs.uncertainty_nm if locs.uncertainty_nm is not None else np.full(len(locs), 10.0)
    site, event = truth.site, truth.event
    sites = truth.sites_nm
    field = float(truth.parameters.get("field_nm", np.ptp(xy)))
    parts = [(frame, xy, sigma, site, event)]
    next_event = int(event.max()) + 1 if len(event) else 0
    n_bg = int(rng.poisson(background_fraction * len(locs))) if background_fraction > 0 else 0
    if n_bg:
        f = rng.integers(0, n_frames, n_bg)
        parts.append((f, rng.uniform(0, field, (n_bg, 2)), np.full(n_bg, float(np.median(sigma))),
                      np.full(n_bg, -1), next_event + np.arange(n_bg)))
        next_event += n_bg
    if n_beads:
        beads = rng.uniform(0.05 * field, 0.95 * field, (int(n_beads), 2))
        f = np.repeat(np.arange(n_frames), int(n_beads))
        b = np.tile(np.arange(int(n_beads)), n_frames)
        pos = beads[b] + drift[f] + rng.normal(0, bead_sigma_nm, (len(f), 2))
        parts.append((f, pos, np.full(len(f), float(bead_sigma_nm)), len(sites) + b, next_event + b))
        sites = np.concatenate([sites, beads])
    frame, xy, sigma, site, event = (np.concatenate([p[k] for p in parts]) for k in range(5))
    order = np.argsort(frame, kind="stable")
    parameters = {**truth.parameters, "background_fraction": background_fraction, "n_bumps": n_bumps,
                  "bump_nm": bump_nm, "n_beads": n_beads, "bead_sigma_nm": bead_sigma_nm}
    new_drift = DriftResult(frames=truth.drift.frames, drift_nm=drift - drift[0], axes=truth.drift.axes,
                            method="truth", parameters=parameters)
    table = LocalizationTable.from_arrays(frame=frame[order], x_nm=xy[order, 0], y_nm=xy[order, 1],
                                          uncertainty_nm=sigma[order], pixel_size_nm=locs.pixel_size_nm,
                                          n_frames=locs.n_frames, metadata={"simulation": parameters})
    return Simulation(locs=table, truth=SimulationTruth(drift=new_drift, sites_nm=sites, site=site[order],
                                                        event=event[order], parameters=parameters))
