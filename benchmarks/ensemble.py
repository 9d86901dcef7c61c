"""Would combining smss-bayes and plss-tracks beat both?  A measured lead, not a product method.

    .venv/bin/python benchmarks/ensemble.py                  # sweep + presets -> results/ensemble.md
    .venv/bin/python benchmarks/ensemble.py --configs 4 --no-presets   # a smoke test

Where ``auto`` with ``quality=True`` runs both candidates anyway (robustness.py), it keeps the one with
the smaller split-half error.  This script measures the alternative of keeping both: the inverse-variance
combination ``w d_smss + (1 - w) d_plss`` with ``w = E_p^-2 / (E_s^-2 + E_p^-2)`` from their split-half
errors ``E`` (smss-bayes's weighed by ``auto.SPLIT_HALF_WEIGHT`` as the pick does): truth-free weights.
The errors of the two methods are partly independent (their correlation ``rho`` per configuration is
listed), which is what a combination gains from.  Lateral axes only (the RMSE convention,
docs/algorithms.md, Accuracy); the robustness sweep's configurations (``robustness.draw_config``) against
the oracle bound, and the simulation presets (seed 1) against the truth.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift.estimators.auto import SPLIT_HALF_WEIGHT, pick_by_split_half
from smlm_drift.metrics import drift_errors_nm
from smlm_drift.simulate import PRESETS, simulate, simulate_preset
from smlm_drift.simulate.confounders import add_confounders
from smlm_drift.simulate.oracle import oracle_drift

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from robustness import draw_config  # noqa: E402  (the sweep's own configurations)

CANDIDATES = ("smss-bayes", "plss-tracks")


def _rms(values: np.ndarray) -> float:
    centred = values - values.mean(axis=0)
    return float(np.sqrt(np.mean(centred**2)))


def compare(sim, reference_nm: float) -> dict:
    """Both candidates (quality=True), the pick, the combination; RMSEs over `reference_nm`."""
    results, errors = {}, {}
    for method in CANDIDATES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results[method] = estimate_drift(sim.locs, method=method, quality=True)
        errors[method] = drift_errors_nm(results[method], sim.truth.drift)[:, :2]
    estimates = {m: r.quality.rmse_estimate_nm for m, r in results.items()}
    pick, _ = pick_by_split_half(estimates, lower_bounds=[m for m, r in results.items()
                                                          if r.quality.rmse_estimate_is_lower_bound])
    weighed = {m: estimates[m] * SPLIT_HALF_WEIGHT.get(m, 1.0) for m in CANDIDATES}
    inverse = {m: 1.0 / weighed[m] ** 2 for m in CANDIDATES}
    w = inverse["smss-bayes"] / sum(inverse.values())
    combined = w * errors["smss-bayes"] + (1 - w) * errors["plss-tracks"]
    a, b = (errors[m] - errors[m].mean(axis=0) for m in CANDIDATES)
    rmse = {m: _rms(e) for m, e in errors.items()}
    best = min(rmse.values())
    return {"smss": rmse["smss-bayes"] / reference_nm, "plss": rmse["plss-tracks"] / reference_nm,
            "pick": pick, "pick_rel": rmse[pick] / reference_nm, "w_smss": w,
            "rho": float(np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b))),
            "combined": _rms(combined) / reference_nm, "combined_over_best": _rms(combined) / best}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configs", type=int, default=20, help="sweep configurations (default 20)")
    parser.add_argument("--no-presets", action="store_true", help="leave the presets out")
    parser.add_argument("--output", default=str(HERE / "results" / "ensemble.md"))
    args = parser.parse_args(argv)
    header = ("| {} | smss-bayes | plss-tracks | auto's pick | rho | w (smss-bayes) | combined | combined / best |\n"
              "|---|---|---|---|---|---|---|---|")
    lines = ["# Combining smss-bayes and plss-tracks (a measured lead)", "", __doc__.split("\n\n", 2)[2].strip(),
             "", "## Robustness sweep (RMSE / oracle)", "", header.format("seed (family)")]
    ratios = []

    def row(label: str, r: dict) -> str:
        ratios.append(r["combined_over_best"])
        return (f"| {label} | {r['smss']:.2f} | {r['plss']:.2f} | {r['pick']} {r['pick_rel']:.2f} | {r['rho']:.2f} | "
                f"{r['w_smss']:.2f} | {r['combined']:.2f} | {r['combined_over_best']:.2f} |")

    for seed in range(args.configs):
        config = draw_config(seed)
        sim = simulate(**config["simulate"], rng=config["seed"])
        sim = add_confounders(sim, **config["confounders"], rng=config["seed"] + 1)
        oracle = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
        lines.append(row(f"{seed} ({config['family']})", compare(sim, oracle)))
        print(lines[-1], flush=True)
    sweep = list(ratios)
    if not args.no_presets:
        lines += ["", "## Presets, seed 1 (RMSE in nm)", "", header.format("preset")]
        for preset in PRESETS:
            lines.append(row(preset, compare(simulate_preset(preset, rng=1), 1.0)))
            print(lines[-1], flush=True)
    lines += ["", "## Summary", "",
              f"- sweep: the combination beats the better of the two on {sum(r < 1 for r in sweep)} of "
              f"{len(sweep)} configurations; combined / best median {np.median(sweep):.2f}, range "
              f"{min(sweep):.2f}-{max(sweep):.2f}"]
    if len(ratios) > len(sweep):
        rest = ratios[len(sweep):]
        lines.append(f"- presets: better than the better of the two on {sum(r < 1 for r in rest)} of {len(rest)}; "
                     f"combined / best {min(rest):.2f}-{max(rest):.2f}")
    Path(args.output).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
