"""Interactive speed: the issue's targets, side by side with Picasso AIM/RCC on the same data in one run.

    .venv-bench/bin/python benchmarks/speed.py            # writes benchmarks/results/speed.md
    .venv-bench/bin/python benchmarks/speed.py --large    # also the 9 M-localization rows (minutes, ~3 GB)
    .venv-bench/bin/python benchmarks/speed.py --before PATH_TO_OLD_SRC   # profile the old code too
    .venv-bench/bin/python benchmarks/speed.py --cli-python .venv/bin/python   # CLI rows in the product's venv

For each target row: our seconds (an in-memory ``estimate_drift`` call, and the whole command-line process
``smlm-drift estimate`` on a ThunderSTORM CSV of the data), Picasso's seconds on the same data in the same
run (in-memory calls, every segmentation listed; the one with its best RMSE is compared), the ratio and the
RMSE.  Then the cancel latency (longest time between two progress checkpoints) per method, the import time,
and where smss-bayes and plss-tracks spend their time (cProfile, grouped by stage).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peers  # noqa: E402

from smlm_drift import METHODS, drift_rmse_nm, estimate_drift, write_localizations  # noqa: E402
from smlm_drift.simulate import simulate_preset  # noqa: E402

SEED = 1
#: The whole CLI process the targets allow, as a multiple of the peer's seconds (AIM for auto; Picasso RCC's
#: fastest segmentation for rcc: 1/3; smss-bayes's target, 2 x AIM, is on the in-memory call).
CLI_BUDGET = {"thesis": 20.0, "dna-paint": 4.0}
AIM_SEGMENTS = (50, 100, 200)
RCC_SEGMENTS = (250, 500, 1000)
#: Frames of the DNA-PAINT preset in the `--large` rows: 9 M localizations.
LARGE_FRAMES = 300_000
#: Cancel latency is measured on these presets for every method.
LATENCY_PRESETS = ("thesis", "dna-paint")


#: Every in-memory call, ours and Picasso's, is timed this many times and the fastest kept (one run of the
#: thesis preset's estimate once read 8.8 s against 3.2 s profiled in the same benchmark: the machine is
#: shared); the CLI rows are best of 2 as well.
TIMED_RUNS = 2


def _quiet(func, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return func(*args, **kwargs)


def ours(sim, method: str, **options) -> dict:
    _quiet(estimate_drift, sim.locs.take(np.arange(min(len(sim.locs), 20_000))), method=method, **options)  # compiled
    seconds = []
    for _ in range(TIMED_RUNS):
        start = time.perf_counter()
        result = _quiet(estimate_drift, sim.locs, method=method, **options)
        seconds.append(time.perf_counter() - start)
    return {"seconds": min(seconds), "rmse": drift_rmse_nm(result, sim.truth.drift),
            "method": result.parameters.get("auto", result.method)}


#: Python of the environment whose ``smlm-drift`` the CLI rows run (``--cli-python``; default this one).
CLI_PYTHON = [sys.executable]


def cli_environment() -> str:
    """The CLI rows' interpreter and its pandas (the reader's speed depends on it: pandas 2's exact float
    parser is ~4x slower than pandas 3's)."""
    code = "import sys, pandas; print(sys.version.split()[0], pandas.__version__)"
    out = subprocess.run([CLI_PYTHON[0], "-c", code], check=True, capture_output=True, text=True).stdout.split()
    return f"`{_shown(CLI_PYTHON[0])}` (Python {out[0]}, pandas {out[1]})"


def _shown(path: str) -> str:
    """`path` relative to the working folder when it lies below it (as the commands in the docs give it)."""
    relative = os.path.relpath(path)
    return path if relative.startswith("..") else relative


def cli_seconds(sim, method: str, folder: Path) -> dict:
    """Whole ``smlm-drift estimate`` process on the data written as ThunderSTORM CSV (best of 2)."""
    csv = folder / f"locs_{len(sim.locs)}.csv"
    if not csv.exists():
        write_localizations(sim.locs, csv, format="thunderstorm")
    exe = Path(CLI_PYTHON[0]).with_name("smlm-drift")
    best = np.inf
    for _ in range(2):
        start = time.perf_counter()
        subprocess.run([str(exe), "estimate", str(csv), "-o", str(folder / "drift.csv"), "--method", method,
                        "--quiet", "--overwrite"], check=True, capture_output=True)
        best = min(best, time.perf_counter() - start)
    return {"seconds": best}


#: Heavy modules a CLI run may load; the floor process imports those the run did.
HEAVY_MODULES = ("numba", "scipy.fft", "scipy.sparse", "scipy.sparse.linalg", "scipy.ndimage", "scipy.optimize",
                 "scipy.spatial", "scipy.signal", "scipy.interpolate", "scipy.stats")
_PROBE = ("import sys; from smlm_drift.cli.main import main; code = main(sys.argv[1:]); "
          "print(' '.join(m for m in {modules!r} if m in sys.modules)); sys.exit(code)")


def cli_floor_seconds(csv: Path, method: str, folder: Path) -> dict:
    """A lower bound of the ``smlm-drift estimate`` process (best of 2): a fresh process of the CLI's Python
    that imports the heavy modules the real run loads (numpy, pandas, scipy's parts, numba: the dependencies
    the package requires) and reads the CSV with :func:`smlm_drift.read_localizations`; no estimate, no
    output, no numba kernel loaded; and (``read``) the process that only reads."""
    probe = subprocess.run([CLI_PYTHON[0], "-c", _PROBE.format(modules=HEAVY_MODULES), "estimate", str(csv), "-o",
                            str(folder / "drift_probe.csv"), "--method", method, "--quiet", "--overwrite"],
                           check=True, capture_output=True, text=True)
    modules = probe.stdout.split()
    read = f"from smlm_drift import read_localizations; read_localizations({str(csv)!r})"
    best = {"read": np.inf, "seconds": np.inf}
    for _ in range(2):
        for key, code in (("read", read), ("seconds", "".join(f"import {m}; " for m in modules) + read)):
            start = time.perf_counter()
            subprocess.run([CLI_PYTHON[0], "-c", code], check=True, capture_output=True)
            best[key] = min(best[key], time.perf_counter() - start)
    return {**best, "modules": modules}


def picasso(sim, kind: str) -> dict:
    """Every segmentation of Picasso AIM or RCC; the row with the best RMSE and the fastest."""
    px = sim.locs.pixel_size_nm
    rows = []
    call = peers.picasso_aim if kind == "aim" else peers.picasso_rcc
    # warmed up like ours: Picasso loads (on a fresh install, compiles) its numba functions on its first call
    # (AIM's first call on the thesis preset took 1.05 s against 0.13 s warm); AIM's smallest segmentation, so
    # that the 20,000 rows make several segments for RCC too
    _quiet(call, sim.locs.take(np.arange(min(len(sim.locs), 20_000))), segmentation=min(AIM_SEGMENTS),
           pixel_size_nm=px)
    for seg in (AIM_SEGMENTS if kind == "aim" else RCC_SEGMENTS):
        runs = [_quiet(call, sim.locs, segmentation=seg, pixel_size_nm=px) for _ in range(TIMED_RUNS)]
        rows.append({"segmentation": seg, "seconds": min(r.seconds for r in runs),
                     "rmse": drift_rmse_nm(runs[-1], sim.truth.drift)})
    return {"best": min(rows, key=lambda r: r["rmse"]), "fastest": min(rows, key=lambda r: r["seconds"]),
            "rows": rows}


def checkpoint_gaps(sim, method: str) -> dict:
    """Longest time (s) between two progress checkpoints, and from the last one to the end; after a warm-up
    run on the first ``WARM_UP_LOCS`` rows, so that loading the compiled kernels (once per process, see
    ``first_call``) is not counted as a stretch of the estimate."""
    _quiet(estimate_drift, sim.locs.take(np.arange(min(WARM_UP_LOCS, len(sim.locs)))), method=method)
    stamps: list[tuple[float, str]] = []

    def progress(done, total, phase):
        stamps.append((time.perf_counter(), phase))

    start = time.perf_counter()
    _quiet(estimate_drift, sim.locs, method=method, progress=progress)
    end = time.perf_counter()
    times = [start] + [t for t, _ in stamps] + [end]
    gaps = np.diff(times)
    worst = int(np.argmax(gaps[:-1])) if len(gaps) > 1 else 0
    after = stamps[worst - 1][1] if worst >= 1 else "(start)"
    return {"gap": float(gaps[:-1].max()) if len(gaps) > 1 else float(gaps[0]), "after": after,
            "tail": float(gaps[-1]), "checkpoints": len(stamps), "seconds": end - start}


#: Rows of the warm-up run before a latency measurement.
WARM_UP_LOCS = 20_000


def first_call_seconds(method: str) -> float:
    """Seconds of the first estimate in a fresh process (kernels loaded from numba's cache) minus those of a
    second, identical one, on 20,000 rows of the thesis preset."""
    code = f"""
import time, warnings, numpy as np
warnings.simplefilter("ignore")
from smlm_drift import estimate_drift
from smlm_drift.simulate import simulate_preset
locs = simulate_preset("thesis", rng=1).locs.take(np.arange({WARM_UP_LOCS}))
t = []
for _ in range(2):
    s = time.perf_counter(); estimate_drift(locs, method={method!r}); t.append(time.perf_counter() - s)
print(t[0] - t[1])
"""
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def import_ratio() -> tuple[float, float]:
    def best(module: str) -> float:
        b = np.inf
        for _ in range(5):
            s = time.perf_counter()
            subprocess.run([sys.executable, "-c", f"import {module}"], check=True)
            b = min(b, time.perf_counter() - s)
        return b

    return best("numpy"), best("smlm_drift")


#: cProfile function names -> stage, for the profile tables (the same for the old and the new code).  cProfile
#: sees the calling thread only: work handed to other threads (a Gaussian filter's other strips, the backward
#: pass) is not in the tables, and the calling thread's wait for it counts as 'other'.
STAGES = (
    ("emission_surfaces", "emissions (compiled)"),
    ("forward_backward", "forward-backward (compiled)"),
    ("pypocketfft", "FFTs"),
    ("correlate1d", "Gaussian filters"),
    ("_nearest_in_frame", "linking (compiled)"),
    ("_mutual_partners", "linking (compiled)"),
    ("_partner_rows", "linking (compiled)"),
    ("_mutual_links", "linking (compiled)"),
    ("linking.py:", "linking (sort, copies)"),
    ("revisit_counts.py:", "data check (revisit count)"),
    ("extent.py:", "robust extent"),
    ("jumps.py:", "stage bumps"),
    ("solveh_banded", "CG preconditioner (banded solves)"),
    ("cho_solve_banded", "CG preconditioner (banded solves)"),
    ("dpttrs", "CG preconditioner (banded solves)"),
    ("_mean_shift_modes", "mean shift (compiled)"),
    ("soft_sites.py:", "soft sites (event shares)"),
    ("_coupling_rows", "sparse matrices"),
    ("scatter_posterior", "posterior reconstruction (compiled)"),
    ("random_walk", "random-walk smoother"),
    ("connected_components", "track components"),
    ("_component_roots", "track components"),
    ("csr", "sparse matrices"),
    ("cg", "conjugate gradients"),
    ("_isolve", "conjugate gradients"),
    ("argsort", "sorting"),
    ("lexsort", "sorting"),
    ("bincount", "histograms (bincount)"),
    ("setulb", "Whittle fit (L-BFGS)"),
)


def profile_table(code: str, env: dict | None = None) -> list[tuple[str, float]]:
    """Run `code` (which defines ``run()``) in a subprocess under cProfile; seconds per stage."""
    script = code + """
import cProfile, pstats, io, json, sys
run(warm=True)
pr = cProfile.Profile(); pr.enable(); run(warm=False); pr.disable()
st = pstats.Stats(pr)
print(json.dumps([(f"{k[0]}:{k[2]}", v[2]) for k, v in st.stats.items()]))
"""
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True, env=env)
    import json

    entries = json.loads(out.stdout.strip().splitlines()[-1])
    totals: dict[str, float] = {}
    total = 0.0
    for name, tottime in entries:
        total += tottime
        stage = next((label for key, label in STAGES if key in name), "other")
        totals[stage] = totals.get(stage, 0.0) + tottime
    return [("total (profiled)", total)] + sorted(totals.items(), key=lambda kv: -kv[1])


PROFILE_CODE = """
import warnings, numpy as np
warnings.simplefilter("ignore")
from smlm_drift import estimate_drift
from smlm_drift.simulate import simulate_preset
sim = simulate_preset({preset!r}, rng=1, **{extra!r})
def run(warm):
    locs = sim.locs.take(np.arange(20000)) if warm else sim.locs
    estimate_drift(locs, method={method!r})
"""


def table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    head = "| " + " | ".join(c[1] for c in columns) + " |\n|" + "---|" * len(columns) + "\n"
    return head + "".join("| " + " | ".join(format(r[c[0]], c[2]) if c[2] else str(r[c[0]]) for c in columns)
                          + " |\n" for r in rows)


#: The sections of the report, in order.
SECTIONS = ("targets", "latency", "profiles")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--large", action="store_true",
                        help="also 9 M localizations (smss-bayes, plss-tracks): their times and profiles")
    parser.add_argument("--before", default=None, help="src folder of an older version, profiled the same way")
    parser.add_argument("--out", default=str(HERE / "results" / "speed.md"))
    parser.add_argument("--cli-python", default=sys.executable,
                        help="Python of the environment whose smlm-drift the CLI rows run, e.g. the product's "
                             ".venv/bin/python as README installs it (default: this Python)")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS),
                        help="sections to run (default all); e.g. --only latency --out results/latency.md")
    args = parser.parse_args(argv)
    CLI_PYTHON[0] = args.cli_python
    text = ["# Interactive speed: targets side by side with Picasso\n",
            f"Machine: {os.cpu_count()} cores; load average at start {os.getloadavg()[0]:.1f} (other work on the "
            f"machine slows every row alike). Seed {SEED}. Seconds are wall clock; 'CLI' is the whole "
            "`smlm-drift estimate` process on a ThunderSTORM CSV of the data (start-up, reading, estimate, "
            "writing), best of 2; Picasso runs in memory, every segmentation listed, the one with its best "
            "RMSE compared; ours and Picasso's in-memory calls each after a warm-up call on 20,000 rows (both "
            f"compile with numba on first use), the fastest of {TIMED_RUNS} timed calls.\n"]
    if "targets" in args.only:
        text.append(f"\nCLI rows run by {cli_environment()}; the in-memory rows and the peers by "
                    f"`{_shown(sys.executable)}` (pandas {__import__('pandas').__version__}).\n")
        text.extend(targets(large=args.large))
    if "latency" in args.only:
        text.extend(latency())
    if "profiles" in args.only:
        text.extend(profiles(before=args.before, large=args.large))
    flags = (" --large" if args.large else "") \
        + ("" if args.cli_python == sys.executable else f" --cli-python {_shown(args.cli_python)}") \
        + ("" if set(args.only) == set(SECTIONS) else " --only " + " ".join(args.only))
    Path(args.out).write_text("".join(text) + f"\n_Generated by `benchmarks/speed.py{flags}`._\n")
    print(f"wrote {args.out}")
    return 0


def targets(*, large: bool) -> list[str]:
    """Import time, the target rows side by side with Picasso, and (`large`) the 9 M rows."""
    text = []
    numpy_s, ours_s = import_ratio()
    text.append(f"\n`import smlm_drift`: {ours_s:.3f} s, `import numpy`: {numpy_s:.3f} s, ratio "
                f"**{ours_s / numpy_s:.2f}** (target ≤ 2.5).\n")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for preset in ("thesis", "dna-paint"):
            sim = simulate_preset(preset, rng=SEED)
            aim = picasso(sim, "aim") if peers.available() else None
            auto = ours(sim, "auto")
            cli = cli_seconds(sim, "auto", folder)
            floor = cli_floor_seconds(folder / f"locs_{len(sim.locs)}.csv", "auto", folder)
            row = {"data": preset, "what": f"auto ({auto['method']})", "seconds": auto["seconds"],
                   "cli": cli["seconds"], "floor": floor["seconds"], "read": floor["read"], "floor_modules": floor["modules"],
                   "rmse": auto["rmse"],
                   "budget": CLI_BUDGET[preset]}
            if aim:
                row.update(peer=f"AIM seg {aim['best']['segmentation']}", peer_s=aim["best"]["seconds"],
                           peer_rmse=aim["best"]["rmse"])
            rows.append(row)
            if preset == "dna-paint":
                bayes = ours(sim, "smss-bayes")
                rows.append({"data": preset, "what": "smss-bayes", "seconds": bayes["seconds"], "cli": float("nan"),
                             "rmse": bayes["rmse"], "budget": 2.0, **({} if not aim else {
                                 "peer": f"AIM seg {aim['best']['segmentation']}", "peer_s": aim["best"]["seconds"],
                                 "peer_rmse": aim["best"]["rmse"]})})
                rcc = ours(sim, "rcc")
                rcc_cli = cli_seconds(sim, "rcc", folder)
                rcc_floor = cli_floor_seconds(folder / f"locs_{len(sim.locs)}.csv", "rcc", folder)
                prcc = picasso(sim, "rcc") if peers.available() else None
                rows.append({"data": preset, "what": "rcc", "seconds": rcc["seconds"], "cli": rcc_cli["seconds"],
                             "floor": rcc_floor["seconds"], "read": rcc_floor["read"], "floor_modules": rcc_floor["modules"],
                             "budget": 1 / 3,
                             "rmse": rcc["rmse"], **({} if not prcc else {
                                 "peer": f"Picasso RCC seg {prcc['fastest']['segmentation']} (fastest)",
                                 "peer_s": prcc["fastest"]["seconds"], "peer_rmse": prcc["fastest"]["rmse"]})})
    for r in rows:
        r.setdefault("peer", "-")
        r.setdefault("peer_s", float("nan"))
        r.setdefault("peer_rmse", float("nan"))
        r["ratio"] = r["cli"] / r["peer_s"] if np.isfinite(r["cli"]) else r["seconds"] / r["peer_s"]
        r.setdefault("floor", float("nan"))
        r.setdefault("read", float("nan"))
        # the seconds the target allows (its factor times the peer's; the CLI process where the target is on it)
        r["budget_s"] = r["budget"] * r["peer_s"] if "budget" in r else float("nan")
        r["floor_ratio"] = r["floor"] / r["peer_s"]
    text.append("\n## Targets\n\n" + table(rows, [
        ("data", "data", ""), ("what", "ours", ""), ("seconds", "estimate (s)", ".2f"), ("cli", "CLI process (s)", ".2f"),
        ("rmse", "RMSE (nm)", ".3f"), ("peer", "peer", ""), ("peer_s", "peer (s)", ".2f"),
        ("peer_rmse", "peer RMSE (nm)", ".3f"), ("ratio", "ours / peer (CLI where given)", ".1f"),
        ("budget_s", "target (s)", ".2f"), ("read", "reading only (s)", ".2f"), ("floor", "CLI floor (s)", ".2f"),
        ("floor_ratio", "floor / peer", ".1f")]))
    text.append("\n'CLI floor': a fresh process of the CLI's Python that only imports the heavy modules the real run "
                "loaded (the package's required dependencies: " + ", ".join(sorted(set(
                    m for r in rows for m in r.get("floor_modules", ())))) + ") and reads the CSV with "
                "`read_localizations`: no estimate, no output, no compiled kernel loaded, so a lower bound of any "
                "CLI run on that file; 'reading only': the process that only reads the CSV; 'target': the seconds "
                "the target allows (the whole CLI process where the target is on it). A CLI target below the "
                "floor cannot be met by a faster estimate.\n")
    text.append("\nTargets: thesis auto ≤ 2 s estimate and CLI ≤ 20 × AIM, RMSE ≤ 3.10 nm; DNA-PAINT auto CLI ≤ 4 × "
                "AIM, RMSE ≤ 0.12 nm; smss-bayes on DNA-PAINT ≤ 2 × AIM; rcc CLI ≥ 3 × faster than Picasso RCC's "
                "fastest segmentation.\n")
    if large:
        big = simulate_preset("dna-paint", rng=SEED, n_frames=LARGE_FRAMES)
        large = []
        for method in ("smss-bayes", "plss-tracks"):
            r = ours(big, method)
            large.append({"method": method, "locs": len(big.locs), "seconds": r["seconds"], "rmse": r["rmse"]})
        text.append("\n## 9 M localizations\n\n" + table(large, [("method", "method", ""), ("locs", "localizations", ",d"),
                                                                 ("seconds", "seconds", ".1f"), ("rmse", "RMSE (nm)", ".3f")]))
        text.append("\nTargets: smss-bayes ≤ 10 s, plss-tracks ≤ 20 s. Memory: `benchmarks/run.py --only scaling`.\n")
    return text


def latency() -> list[str]:
    """The longest stretch between two progress checkpoints, every method on every latency preset."""
    text = []
    latency = []
    for preset in LATENCY_PRESETS:
        sim = simulate_preset(preset, rng=SEED)
        for method in sorted(METHODS):
            g = checkpoint_gaps(sim, method)
            latency.append({"data": preset, "method": method, **g})
    first = [{"method": m, "seconds": first_call_seconds(m)} for m in sorted(METHODS)]
    text.append("\n## Cancel latency: the longest stretch between two progress checkpoints\n\n"
                "A cancel (an exception from the progress callback) takes effect at the next checkpoint, so the "
                "longest stretch bounds the latency.\n\n" + table(latency, [
                    ("data", "data", ""), ("method", "method", ""), ("gap", "longest stretch (s)", ".2f"),
                    ("after", "after the checkpoint", ""), ("tail", "last checkpoint to end (s)", ".2f"),
                    ("checkpoints", "checkpoints", "d"), ("seconds", "run (s)", ".1f")]))
    text.append("\nTarget: ≤ 0.5 s. Each run follows a warm-up run of the method on 20,000 rows.\n")
    text.append("\n### Once per process: loading the compiled kernels\n\nThe first estimate of a process loads "
                "the method's compiled kernels from numba's cache (compiled at the first use after install). "
                "Extra seconds of the first call over a second identical one (20,000 rows of the thesis preset, "
                "fresh process each):\n\n" + table(first, [("method", "method", ""), ("seconds", "first call extra (s)", ".2f")]))
    return text


def profiles(*, before: str | None, large: bool = False) -> list[str]:
    """cProfile stage tables of smss-bayes (thesis) and plss-tracks (DNA-PAINT), with `before`'s code too;
    `large`: both on the 9 M-localization DNA-PAINT set as well."""
    text = []
    cases = [("thesis", "smss-bayes", {}), ("dna-paint", "plss-tracks", {})]
    if large:
        cases += [("dna-paint", method, {"n_frames": LARGE_FRAMES}) for method in ("smss-bayes", "plss-tracks")]
    for preset, method, extra in cases:
        code = PROFILE_CODE.format(preset=preset, method=method, extra=extra)
        # each profiled twice, the second kept: the first fills numba's on-disk cache of every kernel the
        # data reach (a warm-up on 20,000 rows does not reach them all, and an older src has no cache)
        profile_table(code)
        after = profile_table(code)
        cols = [("stage", "stage", ""), ("after", "now (s)", ".2f")]
        data = {stage: {"stage": stage, "after": s, "before": float("nan")} for stage, s in after}
        if before:
            env = {**os.environ, "PYTHONPATH": before}
            profile_table(code, env=env)
            for stage, s in profile_table(code, env=env):
                data.setdefault(stage, {"stage": stage, "after": float("nan")})["before"] = s
            cols.insert(1, ("before", "before (s)", ".2f"))
        data_name = f"{preset} preset" + (f", {extra['n_frames']:,} frames (9 M localizations)" if extra else "")
        text.append(f"\n## Where {method} spends its time ({data_name}, cProfile, one run after a warm-up)\n\n"
                    + table(list(data.values()), cols))
    return text


if __name__ == "__main__":
    sys.exit(main())
