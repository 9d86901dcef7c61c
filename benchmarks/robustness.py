"""Robustness sweep: 24 seeded random configurations of the harder simulation families, every method and
``auto`` against the oracle bound, the calibration of the std and the split-half error against the truth.

    .venv/bin/python benchmarks/robustness.py                 # 24 configurations -> results/robustness.md
    .venv/bin/python benchmarks/robustness.py --configs 4     # a smoke test

Families (drawn per configuration, seeded): DNA-PAINT-like clusters with background (false localizations,
0-15 % of the true ones), stage bumps (0-2 steps of 20-60 nm) and precision varying per localization
(log-normal spread 0-35 %, the uncertainty column says so); dense nanoclusters (10 sites within 25-30 nm,
closer than 3 sigma); beads mixed into a DNA-PAINT field; blinking filaments.  Configurations 0-19 drift
smoothly; 20-23 (one per family) follow a random walk (the thesis's drift model, 0.3-2 nm per frame).  Each
configuration is kept small (<= ~70 k localizations) so the sweep runs in minutes on 2 cores.

Every method runs with ``quality=True`` (split-half error, calibrated std).  ``auto`` is what
``estimate_drift(method="auto", quality=True)`` does: where plss-tracks and smss-bayes contend
(:func:`~smlm_drift.estimators.auto.auto_candidates`) the one with the smaller split-half error, else the
on-time rule's choice; it is computed from the same runs (the split is seeded, so the runs are the ones
auto would make).  ``rule`` is auto's choice without evidence (``quality=False``).  RMSE: docs/algorithms.md, Accuracy;
oracle: :func:`~smlm_drift.simulate.oracle.oracle_drift` (sites known, random-walk prior, step by maximum
likelihood); calibration: rms(error / std) after the mean-offset removal, 1 = the std means what it says.
``plss-tracks hard sites``: plss-tracks with its option ``soft_sites=False`` (each event given to one group;
the default shares it), beside the methods; neither auto nor 'best' uses it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift.estimators.auto import auto_candidates, explain_auto, pick_by_split_half
from smlm_drift.estimators.ensemble import COMBINED, combine_auto_candidates
from smlm_drift.metrics import drift_errors_nm
from smlm_drift.simulate import simulate
from smlm_drift.simulate.confounders import add_confounders
from smlm_drift.simulate.oracle import oracle_drift

HERE = Path(__file__).resolve().parent
METHODS = ("rcc", "smss-bayes", "plss-tracks")
#: Options that are not defaults, run beside the methods (not in auto's choice nor in 'best').
VARIANTS = {"plss-tracks hard sites": ("plss-tracks", {"soft_sites": False})}
#: Configurations from this seed on drift as a random walk instead of smoothly.
RANDOM_WALK_FROM = 20
COLUMNS = METHODS + tuple(VARIANTS)
FAMILIES = ("paint-bg-bump", "dense-clusters", "paint-beads", "filaments-bg")


def draw_config(seed: int) -> dict:
    """One random configuration (family and its parameters) from `seed`."""
    rng = np.random.default_rng(1000 + seed)
    family = FAMILIES[seed % len(FAMILIES)]
    n_frames = int(rng.integers(1500, 2501))
    drift_max = float(rng.uniform(100, 300))
    base = {"drift": "smooth", "drift_max_nm": drift_max, "n_frames": n_frames,
            "sigma_spread": float(rng.uniform(0.0, 0.35))}
    extra = {"background_fraction": 0.0, "n_bumps": 0, "bump_nm": 40.0, "n_beads": 0}
    if family == "paint-bg-bump":
        base.update(structure="clusters", n_clusters=int(rng.integers(100, 200)), sites_per_cluster=12,
                    cluster_radius_nm=40.0, field_nm=12_000.0, locs_per_frame=float(rng.uniform(15, 30)),
                    on_time_frames=float(rng.uniform(3, 6)), sigma_nm=float(rng.uniform(5, 9)))
        extra.update(background_fraction=float(rng.uniform(0.05, 0.15)), n_bumps=int(rng.integers(1, 3)),
                     bump_nm=float(rng.uniform(20, 60)))
    elif family == "dense-clusters":
        base.update(structure="clusters", n_clusters=int(rng.integers(80, 160)), sites_per_cluster=10,
                    cluster_radius_nm=float(rng.uniform(25, 30)), field_nm=12_000.0,
                    locs_per_frame=float(rng.uniform(15, 30)), on_time_frames=float(rng.uniform(3, 6)),
                    sigma_nm=float(rng.uniform(6, 10)))
    elif family == "paint-beads":
        base.update(structure="clusters", n_clusters=int(rng.integers(100, 200)), sites_per_cluster=12,
                    cluster_radius_nm=40.0, field_nm=12_000.0, locs_per_frame=float(rng.uniform(15, 30)),
                    on_time_frames=float(rng.uniform(3, 6)), sigma_nm=float(rng.uniform(5, 9)))
        extra.update(n_beads=int(rng.integers(1, 6)))
    else:
        base.update(structure="filaments", n_filaments=int(rng.integers(8, 16)), field_nm=8_000.0,
                    locs_per_frame=float(rng.uniform(10, 25)), on_time_frames=float(rng.uniform(1.3, 2.5)),
                    sigma_nm=float(rng.uniform(8, 12)))
        extra.update(background_fraction=float(rng.uniform(0.0, 0.15)), n_bumps=int(rng.integers(0, 2)),
                     bump_nm=float(rng.uniform(20, 60)))
    if seed >= RANDOM_WALK_FROM:  # drawn last: the smooth configurations' draws stay as they were
        del base["drift_max_nm"]
        base.update(drift="random_walk", drift_step_nm=float(rng.uniform(0.3, 2.0)))
    return {"seed": seed, "family": family, "simulate": base, "confounders": extra}


def run_config(config: dict) -> dict:
    sim = simulate(**config["simulate"], rng=config["seed"])
    sim = add_confounders(sim, **config["confounders"], rng=config["seed"] + 1)
    oracle = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
    row = {"config": config, "n_localizations": len(sim.locs), "oracle_nm": oracle, "methods": {}}
    results = {}
    for column in COLUMNS:
        method, options = VARIANTS.get(column, (column, {}))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            start = time.perf_counter()
            result = estimate_drift(sim.locs, method=method, quality=True, **options)
            seconds = time.perf_counter() - start
        if column in METHODS:
            results[method] = result
        rmse = drift_rmse_nm(result, sim.truth.drift)
        calibration = None
        if result.std_nm is not None:
            errors = drift_errors_nm(result, sim.truth.drift)
            calibration = float(np.sqrt(np.mean((errors / result.std_nm[:, :2]) ** 2)))
        estimate = result.quality.rmse_estimate_nm
        row["methods"][column] = {"rmse_nm": rmse, "over_oracle": rmse / oracle, "calibration": calibration,
                                  "split_half_ratio": None if estimate is None else estimate / rmse,
                                  "seconds": seconds}
    candidates = auto_candidates(sim.locs)
    rule = explain_auto(sim.locs)[0]
    if len(candidates) > 1:
        auto, reason = pick_by_split_half({c: results[c].quality.rmse_estimate_nm for c in candidates})
    else:
        auto, reason = candidates[0], "rule"
    best = min(row["methods"][m]["rmse_nm"] for m in METHODS)
    row["auto"] = {"method": auto, "reason": reason, "rule": rule,
                   "over_best": row["methods"][auto]["rmse_nm"] / best,
                   "rule_over_best": row["methods"][rule]["rmse_nm"] / best,
                   "over_oracle": row["methods"][auto]["over_oracle"]}
    # what estimate_drift(method="auto", quality=True) returns where both candidates have an error estimate
    combined = combine_auto_candidates(sim.locs, {c: results[c] for c in candidates}) if len(candidates) > 1 else None
    if combined is not None:
        rmse = drift_rmse_nm(combined, sim.truth.drift)
        errors = drift_errors_nm(combined, sim.truth.drift)
        row["auto"].update({"method": COMBINED, "reason": combined.quality.auto_reason, "pick": auto,
                            "pick_over_best": row["auto"]["over_best"], "over_best": rmse / best,
                            "over_oracle": rmse / oracle, "rmse_nm": rmse,
                            "calibration": float(np.sqrt(np.mean((errors / combined.std_nm[:, :2]) ** 2))),
                            "split_half_ratio": combined.quality.rmse_estimate_nm / rmse})
    return row


def _fmt(value: float | None, spec: str = ".2f") -> str:
    return "–" if value is None else format(value, spec)


def _walks(config: dict) -> bool:
    return config["simulate"]["drift"] == "random_walk"


def _label(config: dict) -> str:
    """The family, and the drift when it is a random walk."""
    return config["family"] + (", random walk" if _walks(config) else "")


def markdown(rows: list[dict]) -> str:
    head = ["# Robustness sweep: harder simulation families", "", __doc__.split("\n\n", 2)[2].strip(), "",
            "Per configuration: RMSE / oracle (calibration rms(error/std); split-half error / true RMSE).", "",
            "auto with `quality=True` returns the combination of its two candidates weighed by their split-half "
            "errors (smlm_drift.estimators.ensemble, method `smss-bayes + plss-tracks`); the one those errors pick "
            "alone and the on-time rule's choice (auto without `quality`) are listed beside it.", "",
            "| seed | family | locs | oracle (nm) | " + " | ".join(COLUMNS) + " | auto (calibration; split-half) "
            "| auto / best | pick / best | rule / best |",
            "|---|---|---|---|" + "---|" * len(COLUMNS) + "---|---|---|---|"]
    for r in rows:
        cells = []
        for m in COLUMNS:
            v = r["methods"][m]
            cells.append(f"{v['over_oracle']:.2f} ({_fmt(v['calibration'])}; {_fmt(v['split_half_ratio'])})")
        a = r["auto"]
        pick = a.get("pick", a["method"])
        head.append(f"| {r['config']['seed']} | {_label(r['config'])} | {r['n_localizations']:,} | "
                    f"{r['oracle_nm']:.3f} | " + " | ".join(cells) + f" | {a['method']} "
                    f"({_fmt(a.get('calibration'))}; {_fmt(a.get('split_half_ratio'))}) | {a['over_best']:.2f} | "
                    f"{pick} {a.get('pick_over_best', a['over_best']):.2f} | {a['rule']} {a['rule_over_best']:.2f} |")
    head += ["", "## Summary", ""]
    for m in COLUMNS:
        cal = [r["methods"][m]["calibration"] for r in rows if r["methods"][m]["calibration"] is not None]
        ratio = [r["methods"][m]["split_half_ratio"] for r in rows if r["methods"][m]["split_half_ratio"]]
        over = [r["methods"][m]["over_oracle"] for r in rows]
        line = f"- {m}: RMSE/oracle median {np.median(over):.2f}, max {max(over):.2f}"
        if cal:
            inside = sum(0.7 <= c <= 1.4 for c in cal)
            line += f"; calibration in [0.7, 1.4] on {inside} of {len(cal)} (range {min(cal):.2f}-{max(cal):.2f})"
        if ratio:
            inside = sum(0.5 <= x <= 2.0 for x in ratio)
            line += (f"; split-half ratio in [0.5, 2] on {inside} of {len(ratio)} "
                     f"(range {min(ratio):.2f}-{max(ratio):.2f})")
        head.append(line)
    over_best = [r["auto"]["over_best"] for r in rows]
    pick_best = [r["auto"].get("pick_over_best", r["auto"]["over_best"]) for r in rows]
    rule_best = [r["auto"]["rule_over_best"] for r in rows]
    head.append(f"- auto (quality=True): within 1.2x of the best method on {sum(x <= 1.2 for x in over_best)} of "
                f"{len(rows)} (range {min(over_best):.2f}-{max(over_best):.2f}x); the split-half pick alone: "
                f"{sum(x <= 1.2 for x in pick_best)} of {len(rows)} (worst {max(pick_best):.2f}x); the on-time rule "
                f"alone: {sum(x <= 1.2 for x in rule_best)} of {len(rows)} (worst {max(rule_best):.2f}x)")
    cal = [r["auto"]["calibration"] for r in rows if r["auto"].get("calibration") is not None]
    ratio = [r["auto"]["split_half_ratio"] for r in rows if r["auto"].get("split_half_ratio") is not None]
    if cal:
        head.append(f"- auto's combination: calibration in [0.7, 1.4] on {sum(0.7 <= c <= 1.4 for c in cal)} of "
                    f"{len(cal)} (range {min(cal):.2f}-{max(cal):.2f}); split-half ratio in [0.5, 2] on "
                    f"{sum(0.5 <= x <= 2.0 for x in ratio)} of {len(ratio)} (range {min(ratio):.2f}-{max(ratio):.2f})")
    for family in FAMILIES + ("random walk",):
        fam = [r for r in rows if (_walks(r["config"]) if family == "random walk" else _label(r["config"]) == family)]
        if fam:
            parts = ", ".join(f"{m} max {max(r['methods'][m]['over_oracle'] for r in fam):.2f}x" for m in COLUMNS)
            auto = max(r["auto"]["over_oracle"] for r in fam)
            head.append(f"- {family} ({len(fam)} configurations): RMSE/oracle {parts}; auto max {auto:.2f}x")
    return "\n".join(head) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configs", type=int, default=24, help="number of configurations (default 24: 20 smooth, "
                        "4 random-walk drift)")
    parser.add_argument("--output", default=str(HERE / "results" / "robustness.md"))
    args = parser.parse_args(argv)
    rows = []
    for seed in range(args.configs):
        start = time.perf_counter()
        rows.append(run_config(draw_config(seed)))
        r = rows[-1]
        print(f"{seed} {r['config']['family']} {r['n_localizations']:,} locs oracle {r['oracle_nm']:.3f}: "
              + ", ".join(f"{m} {v['over_oracle']:.2f}x" for m, v in r["methods"].items())
              + f"; auto {r['auto']['method']} {r['auto']['over_best']:.2f}x best ({time.perf_counter() - start:.0f} s)",
              flush=True)
        Path(args.output).with_suffix(".json").write_text(json.dumps(rows, indent=1))
    Path(args.output).write_text(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
