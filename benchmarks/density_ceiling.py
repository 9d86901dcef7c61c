"""How far the SMSS smoother is from the oracle because its density is estimated from the data.

    .venv/bin/python benchmarks/density_ceiling.py

On the `thesis` preset (seed 1), one forward-backward pass of the smss-bayes emissions with the true
random-walk step, started near the truth, against three reference densities:

- ``sites``: the generating density itself (every localization's true site, blurred by the 10 nm
  localization precision): what the estimator could reach with a perfect density;
- ``corrected``: the localizations corrected by the true drift, smoothed as smss-bayes does
  (leave-event-out): the best density the data themselves can give;
- ``jittered``: the same, corrected by the true drift plus white noise of the size of our error;
- ``oriented``: the corrected data smoothed along the filaments and sharpened across them
  (:mod:`smlm_drift.estimators.smss.oriented_density`, what smss-bayes uses on line-like data).

Prints the drift RMSE (nm) of each, for the default grid/smoothing and a finer one.  No link step
measurements (they would lower every row alike).
"""

from __future__ import annotations

import warnings

import numpy as np

from smlm_drift import drift_rmse_nm
from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.grid import histogram_grid, make_grid
from smlm_drift.estimators.smss.bayes_defaults import blinking_events, consecutive_links
from smlm_drift.estimators.smss.bins import bin_localizations
from smlm_drift.estimators.smss.density import DENSITY_FLOOR, density_grid, normalised
from smlm_drift.estimators.smss.emissions import emissions
from smlm_drift.estimators.smss.kernels import forward_backward
from smlm_drift.estimators.smss.oriented_density import oriented_density, oriented_kernels
from smlm_drift.simulate import simulate_preset
from smlm_drift.simulate.oracle import oracle_drift

STEP_NM = 4.0  # the preset's true random-walk step
JITTER_NM = 3.4  # about the smss-bayes error on this preset


def run(sim, density: str, grid_nm: float, smooth_nm: float) -> float:
    locs = sim.locs
    xy = locs.positions_nm(("x", "y"))
    bins = bin_localizations(locs, 1)
    centres, n_bins = bins.centres, bins.n
    true = sim.truth.drift.at(centres)[:, :2]
    grid = make_grid(xy, pixel_nm=grid_nm, pad_nm=200.0)
    coords = np.column_stack([(xy[:, 1] - grid.y0) / grid_nm, (xy[:, 0] - grid.x0) / grid_nm])
    truth_per_loc = sim.truth.drift.at(locs.frame.astype(float))[:, :2]
    if density == "sites":
        log_theta = density_grid(sim.truth.sites_nm[sim.truth.site][:, :2], grid, smooth_sigma_nm=10.0)
        events = blinking_events(len(locs), np.empty((0, 2), np.int64))
        n_weight = 1e30  # the generating density holds no localization: nothing to leave out
    elif density == "oriented":
        hist = histogram_grid(xy - truth_per_loc, grid).astype(float)
        kernels = oriented_kernels(hist, smooth_px=smooth_nm / grid_nm)
        theta = oriented_density(hist, kernels)
        n_weight = float(theta.sum()) * (1 + DENSITY_FLOOR)
        log_theta = np.log(normalised(theta))
        events = blinking_events(len(locs), consecutive_links(locs))
    else:
        shift = truth_per_loc
        if density == "jittered":
            frames = np.arange(locs.last_frame + 1)
            noisy = sim.truth.drift.at(frames.astype(float))[:, :2] + np.random.default_rng(5).normal(
                0, JITTER_NM, (len(frames), 2))
            shift = noisy[locs.frame]
        log_theta = density_grid(xy - shift, grid, smooth_sigma_nm=smooth_nm)
        events = blinking_events(len(locs), consecutive_links(locs))
        n_weight = len(locs) * (1 + DENSITY_FLOOR)
    d0 = true + np.random.default_rng(0).normal(0, 3.0, true.shape)
    w = int(np.ceil(25.0 / grid_nm))
    kernel_var = np.full(n_bins, ((10.0 if density == "sites" else smooth_nm) / grid_nm) ** 2)
    log_e = emissions(np.exp(log_theta), coords, bins, d0 / grid_nm, w, kernel_var_px=kernel_var, events=events,
                      n_weight=n_weight, kernels=kernels if density == "oriented" else None)
    shift_px = np.diff(d0 / grid_nm, axis=0)
    zeros = np.zeros(len(shift_px))
    sigma = np.full(len(shift_px), STEP_NM / grid_nm)
    post, _, _ = forward_backward(log_e, shift_px[:, 0].copy(), shift_px[:, 1].copy(), zeros, zeros, sigma, sigma)
    steps = np.arange(-w, w + 1)
    est = d0 + np.column_stack([post.sum(axis=1) @ steps, post.sum(axis=2) @ steps]) * grid_nm
    return drift_rmse_nm(DriftResult(frames=centres.astype(int), drift_nm=est - est[0], axes=("x", "y")),
                         sim.truth.drift)


def main() -> None:
    warnings.simplefilter("ignore")
    sim = simulate_preset("thesis", rng=np.random.default_rng(1))
    print(f"oracle bound {drift_rmse_nm(oracle_drift(sim), sim.truth.drift):.2f} nm")
    for grid_nm, smooth_nm in ((6.7, 10.0), (3.0, 5.0)):
        for density in ("sites", "corrected", "jittered", "oriented"):
            print(f"grid {grid_nm} nm, smoothing {smooth_nm} nm, {density:9s} density: "
                  f"{run(sim, density, grid_nm, smooth_nm):.2f} nm")


if __name__ == "__main__":
    main()
