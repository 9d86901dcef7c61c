"""The thesis-preset target (smss-bayes within 1.3x the oracle bound) over several realisations.

    .venv/bin/python benchmarks/thesis_seeds.py

comparison.md runs one realisation (seed 1); this runs seeds 1-4 of the same preset and prints, per seed,
the oracle bound, smss-bayes at its defaults and the ratio (nm, docs/algorithms.md, Accuracy).
"""

from __future__ import annotations

import warnings

import numpy as np

from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift.simulate import simulate_preset
from smlm_drift.simulate.oracle import oracle_drift

SEEDS = (1, 2, 3, 4)


def main() -> None:
    warnings.simplefilter("ignore")
    ratios = []
    for seed in SEEDS:
        sim = simulate_preset("thesis", rng=np.random.default_rng(seed))
        oracle = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
        ours = drift_rmse_nm(estimate_drift(sim.locs, method="smss-bayes"), sim.truth.drift)
        ratios.append(ours / oracle)
        print(f"seed {seed}: oracle {oracle:.2f} nm, smss-bayes {ours:.2f} nm, ratio {ours / oracle:.3f}", flush=True)
    print(f"ratio: mean {np.mean(ratios):.3f}, largest {np.max(ratios):.3f}")


if __name__ == "__main__":
    main()
