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

    .venv/bin/python benchmarks/density_ceiling.py --sweep-config 21

does the same on a random-walk configuration of benchmarks/robustness.py (its step as the true step, the
localization precision as the smoothing, the jitter the size of smss-bayes's error there, measured in the run).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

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


def run(sim, density: str, grid_nm: float, smooth_nm: float, *, step_nm: float = STEP_NM,
        jitter_nm: float = JITTER_NM, sites_sigma_nm: float = 10.0) -> float:
    locs = sim.locs
    xy = locs.positions_nm(("x", "y"))
    bins = bin_localizations(locs, 1)
    centres, n_bins = bins.centres, bins.n
    true = sim.truth.drift.at(centres)[:, :2]
    grid = make_grid(xy, pixel_nm=grid_nm, pad_nm=200.0)
    coords = np.column_stack([(xy[:, 1] - grid.y0) / grid_nm, (xy[:, 0] - grid.x0) / grid_nm])
    truth_per_loc = sim.truth.drift.at(locs.frame.astype(float))[:, :2]
    if density == "sites":
        log_theta = density_grid(sim.truth.sites_nm[sim.truth.site][:, :2], grid, smooth_sigma_nm=sites_sigma_nm)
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
                0, jitter_nm, (len(frames), 2))
            shift = noisy[locs.frame]
        log_theta = density_grid(xy - shift, grid, smooth_sigma_nm=smooth_nm)
        events = blinking_events(len(locs), consecutive_links(locs))
        n_weight = len(locs) * (1 + DENSITY_FLOOR)
    d0 = true + np.random.default_rng(0).normal(0, 3.0, true.shape)
    w = int(np.ceil(25.0 / grid_nm))
    kernel_var = np.full(n_bins, ((sites_sigma_nm if density == "sites" else smooth_nm) / grid_nm) ** 2)
    log_e = emissions(np.exp(log_theta), coords, bins, d0 / grid_nm, w, kernel_var_px=kernel_var, events=events,
                      n_weight=n_weight, kernels=kernels if density == "oriented" else None)
    shift_px = np.diff(d0 / grid_nm, axis=0)
    zeros = np.zeros(len(shift_px))
    sigma = np.full(len(shift_px), step_nm / grid_nm)
    post, _, _ = forward_backward(log_e, shift_px[:, 0].copy(), shift_px[:, 1].copy(), zeros, zeros, sigma, sigma)
    steps = np.arange(-w, w + 1)
    est = d0 + np.column_stack([post.sum(axis=1) @ steps, post.sum(axis=2) @ steps]) * grid_nm
    return drift_rmse_nm(DriftResult(frames=centres.astype(int), drift_nm=est - est[0], axes=("x", "y")),
                         sim.truth.drift)


def sweep_config(seed: int) -> None:
    """The rows for configuration `seed` of benchmarks/robustness.py (a random walk)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from robustness import draw_config

    from smlm_drift import estimate_drift
    from smlm_drift.estimators.common.defaults import median_uncertainty_nm
    from smlm_drift.simulate import simulate
    from smlm_drift.simulate.confounders import add_confounders

    config = draw_config(seed)
    if config["simulate"]["drift"] != "random_walk":
        raise SystemExit(f"configuration {seed} drifts smoothly; the smoother's prior here is a random walk: "
                         "pass one of the random-walk configurations (20-23)")
    sim = add_confounders(simulate(**config["simulate"], rng=seed), **config["confounders"], rng=seed + 1)
    step = config["simulate"]["drift_step_nm"]
    sigma = median_uncertainty_nm(sim.locs)
    ours = drift_rmse_nm(estimate_drift(sim.locs, method="smss-bayes"), sim.truth.drift)
    print(f"configuration {seed} ({config['family']}, random walk {step:.2f} nm per frame, precision {sigma:.1f} nm)")
    print(f"oracle bound {drift_rmse_nm(oracle_drift(sim), sim.truth.drift):.2f} nm; smss-bayes {ours:.2f} nm")
    for grid_nm, smooth_nm in ((0.67 * sigma, sigma), (3.0, 0.5 * sigma)):
        for density in ("sites", "corrected", "jittered"):
            rmse = run(sim, density, grid_nm, smooth_nm, step_nm=step, jitter_nm=ours, sites_sigma_nm=sigma)
            print(f"grid {grid_nm:.1f} nm, smoothing {smooth_nm:.1f} nm, {density:9s} density: {rmse:.2f} nm")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sweep-config", type=int, default=None,
                        help="a random-walk configuration of benchmarks/robustness.py instead of the thesis preset")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    if args.sweep_config is not None:
        sweep_config(args.sweep_config)
        return
    sim = simulate_preset("thesis", rng=np.random.default_rng(1))
    print(f"oracle bound {drift_rmse_nm(oracle_drift(sim), sim.truth.drift):.2f} nm")
    for grid_nm, smooth_nm in ((6.7, 10.0), (3.0, 5.0)):
        for density in ("sites", "corrected", "jittered", "oriented"):
            print(f"grid {grid_nm} nm, smoothing {smooth_nm} nm, {density:9s} density: "
                  f"{run(sim, density, grid_nm, smooth_nm):.2f} nm")


if __name__ == "__main__":
    main()
