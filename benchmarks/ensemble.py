"""Would combining smss-bayes and plss-tracks beat both?  A measured lead, not a product method.

    .venv/bin/python benchmarks/ensemble.py                  # sweep + presets -> results/ensemble.md
    .venv/bin/python benchmarks/ensemble.py --configs 4 --no-presets   # a smoke test

``auto`` with ``quality=True`` runs both candidates and keeps both, combined as below, where their
split-half errors are within 1.6x of each other (smlm_drift.estimators.ensemble), else the one with the
smaller error.  This script measures, on every configuration, picking against keeping both: the inverse-variance
combination ``w d_smss + (1 - w) d_plss`` with ``w = E_p^-2 / (E_s^-2 + E_p^-2)`` from their split-half
errors ``E`` (smss-bayes's weighed by ``auto.SPLIT_HALF_WEIGHT`` as the pick does): truth-free weights.
The errors of the two methods are partly independent (their correlation ``rho`` against the truth is
listed, and the truth-free one of the two methods' half differences on the same split), which is what a
combination gains from; the second weight, ``w = (E_p^2 - rho E_s E_p) / (E_s^2 + E_p^2 - 2 rho E_s E_p)``
with the halves' ``rho`` (clipped to [0, 1]), is the minimum-variance one for correlated errors.  Lateral axes only (the RMSE convention,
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
from smlm_drift.estimators.auto import pick_by_split_half, weighed_error
from smlm_drift.estimators.quality import split_half_error
from smlm_drift.estimators.registry import halves_options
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
    weighed = {m: weighed_error(m, estimates[m]) for m in CANDIDATES}
    inverse = {m: 1.0 / weighed[m] ** 2 for m in CANDIDATES}
    w = inverse["smss-bayes"] / sum(inverse.values())
    # the same split for both methods (split_half_error's seeded default, as quality=True used): the
    # correlation of the two methods' half differences estimates that of their errors, truth-free
    differences = {}
    for method, result in results.items():
        options = halves_options(method, {}, result)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            split = split_half_error(sim.locs, result,
                                     estimate=lambda half, m=method, o=options: estimate_drift(half, method=m, **o))
        a_half, b_half = split.halves
        differences[method] = (a_half.at(result.frames, axes=("x", "y"))
                               - b_half.at(result.frames, axes=("x", "y")))
    ds, dp = (differences[m] - differences[m].mean(axis=0) for m in CANDIDATES)
    rho_halves = float(np.sum(ds * dp) / np.sqrt(np.sum(ds * ds) * np.sum(dp * dp)))
    s_s, s_p = weighed["smss-bayes"], weighed["plss-tracks"]
    w_rho = float(np.clip((s_p**2 - rho_halves * s_s * s_p) / (s_s**2 + s_p**2 - 2 * rho_halves * s_s * s_p), 0, 1))
    a, b = (errors[m] - errors[m].mean(axis=0) for m in CANDIDATES)
    rmse = {m: _rms(e) for m, e in errors.items()}
    best = min(rmse.values())

    def combined(weight: float) -> float:
        return _rms(weight * errors["smss-bayes"] + (1 - weight) * errors["plss-tracks"])

    return {"smss": rmse["smss-bayes"] / reference_nm, "plss": rmse["plss-tracks"] / reference_nm,
            "pick": pick, "pick_rel": rmse[pick] / reference_nm, "w_smss": w,
            "rho": float(np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b))), "rho_halves": rho_halves,
            "combined": combined(w) / reference_nm, "combined_over_best": combined(w) / best,
            "w_rho": w_rho, "combined_rho": combined(w_rho) / reference_nm, "rho_over_best": combined(w_rho) / best}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configs", type=int, default=20, help="sweep configurations (default 20)")
    parser.add_argument("--no-presets", action="store_true", help="leave the presets out")
    parser.add_argument("--output", default=str(HERE / "results" / "ensemble.md"))
    args = parser.parse_args(argv)
    header = ("| {} | smss-bayes | plss-tracks | auto's pick | rho (truth; halves) | w (smss-bayes) | combined | "
              "combined / best | w with rho | combined | combined / best |\n|---|---|---|---|---|---|---|---|---|---|---|")
    lines = ["# Combining smss-bayes and plss-tracks (a measured lead)", "", __doc__.split("\n\n", 2)[2].strip(),
             "", "## Robustness sweep (RMSE / oracle)", "", header.format("seed (family)")]
    ratios, ratios_rho = [], []

    def row(label: str, r: dict) -> str:
        ratios.append(r["combined_over_best"])
        ratios_rho.append(r["rho_over_best"])
        return (f"| {label} | {r['smss']:.2f} | {r['plss']:.2f} | {r['pick']} {r['pick_rel']:.2f} | {r['rho']:.2f}; "
                f"{r['rho_halves']:.2f} | {r['w_smss']:.2f} | {r['combined']:.2f} | {r['combined_over_best']:.2f} | "
                f"{r['w_rho']:.2f} | {r['combined_rho']:.2f} | {r['rho_over_best']:.2f} |")

    for seed in range(args.configs):
        config = draw_config(seed)
        sim = simulate(**config["simulate"], rng=config["seed"])
        sim = add_confounders(sim, **config["confounders"], rng=config["seed"] + 1)
        oracle = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
        lines.append(row(f"{seed} ({config['family']})", compare(sim, oracle)))
        print(lines[-1], flush=True)
    sweep, sweep_rho = list(ratios), list(ratios_rho)
    if not args.no_presets:
        lines += ["", "## Presets, seed 1 (RMSE in nm)", "", header.format("preset")]
        for preset in PRESETS:
            lines.append(row(preset, compare(simulate_preset(preset, rng=1), 1.0)))
            print(lines[-1], flush=True)
    lines += ["", "## Summary", ""]
    for name, values, n_sweep in (("inverse-variance weights", ratios, len(sweep)),
                                  ("weights with the halves' correlation", ratios_rho, len(sweep_rho))):
        on_sweep, rest = values[:n_sweep], values[n_sweep:]
        lines.append(f"- {name}: on the sweep better than the better of the two on {sum(r < 1 for r in on_sweep)} "
                     f"of {len(on_sweep)} (combined / best median {np.median(on_sweep):.2f}, "
                     f"{min(on_sweep):.2f}-{max(on_sweep):.2f})"
                     + (f"; on the presets on {sum(r < 1 for r in rest)} of {len(rest)} ({min(rest):.2f}-{max(rest):.2f})"
                        if rest else ""))
    Path(args.output).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
