"""Regenerate every benchmark table and plot into benchmarks/results/.

    .venv-bench/bin/python benchmarks/run.py            # full run (several minutes on 2 cores)
    .venv-bench/bin/python benchmarks/run.py --quick    # smaller data, for a smoke test

Accuracy is the drift RMSE of docs/algorithms.md, Accuracy (mean offset removed per axis, then the per-axis RMS over
all frames) against the simulator's truth; seconds are the wall-clock time of the estimation call.
Peers (Picasso RCC and AIM, locan's cross-correlation) run when ``picassosr`` / ``locan`` are installed
(``pip install -e ".[bench]"``).  The slow peers join the comparison only when asked for:

    .venv-bench/bin/python benchmarks/run.py --only comparison --peers dme,basdi

DME (``benchmarks/peers_dme.py``, ``pip install dme``; 5-22 min per 100k localizations on 2 cores) with 1 and 10
frames per spline knot, BaSDI (``benchmarks/basdi_peer.py``; about 1 min per 100k localizations with single-frame
bins, more with more states) with 1 and 10 frames per bin and a window sized from our RCC.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import basdi_peer  # noqa: E402
import peers  # noqa: E402
import peers_dme  # noqa: E402
import peers_locan  # noqa: E402

import smlm_drift  # noqa: E402
from smlm_drift import drift_rmse_nm, estimate_drift  # noqa: E402
from smlm_drift.estimators.common.linking import link_frames  # noqa: E402
from smlm_drift.simulate import score_links, simulate_preset  # noqa: E402
from smlm_drift.simulate.oracle import oracle_drift  # noqa: E402

SEED = 1
OURS = ("dcc", "mcc", "rcc", "smss1d", "smss2d", "smss-bayes", "plss", "plss-tracks")
PICASSO_RCC_SEGMENTS = (250, 500, 1000)
PICASSO_AIM_SEGMENTS = (50, 100, 200)
PLSS_RADII_NM = (20.0, 80.0)
#: Peers too slow for every run, added by ``--peers``.
SLOW_PEERS = ("dme", "basdi")
#: BaSDI's bin lengths (frames) in the comparison.
BASDI_BIN_FRAMES = (1, 10)
SCALING_METHODS = ("rcc", "smss1d", "smss2d", "smss-bayes", "plss", "plss-tracks")
#: At ~9 M localizations the greedy SMSS variants take minutes per run; they are left out there.
SCALING_METHODS_LARGEST = ("rcc", "smss-bayes", "plss", "plss-tracks")


def datasets(quick: bool) -> dict[str, dict]:
    frames = {"n_frames": 3000} if quick else {}
    paint_frames = {"n_frames": 6000} if quick else {}
    return {
        "thesis (random walk 4 nm/frame)": {"preset": "thesis", **frames},
        "thesis sample, smooth 300 nm drift": {"preset": "thesis", "drift": "smooth", "drift_max_nm": 300.0, **frames},
        "thesis sample, smooth drift with a 60 nm step": {"preset": "thesis", "drift": "step", "drift_max_nm": 200.0,
                                                          "step_nm": 60.0, **frames},
        "DNA-PAINT-like, smooth drift": {"preset": "dna-paint", **paint_frames},
    }


def machine() -> str:
    import scipy

    versions = f"numpy {np.__version__}, scipy {scipy.__version__}, smlm_drift {smlm_drift.__version__}"
    if peers.available():
        from importlib.metadata import version

        versions += f", picassosr {version('picassosr')}"
    if peers_locan.available():
        from importlib.metadata import version

        versions += f", locan {version('locan')}"
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
            f"{versions}")


def run_ours(sim, method: str, **options) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        result = estimate_drift(sim.locs, method=method, **options)
        seconds = time.perf_counter() - start
    return {"method": method, "setting": "defaults" if not options else str(options),
            "rmse": drift_rmse_nm(result, sim.truth.drift), "seconds": seconds}


def run_slow_peers(sim, slow_peers: tuple[str, ...]) -> list[dict]:
    """Rows of the slow peers named in `slow_peers` (a subset of ``SLOW_PEERS``) on `sim`."""
    unknown = sorted(set(slow_peers) - set(SLOW_PEERS))
    if unknown:
        raise ValueError(f"unknown slow peer(s) {unknown}; choose from {list(SLOW_PEERS)}")
    rows = []
    px = sim.locs.pixel_size_nm
    if "dme" in slow_peers:
        if not peers_dme.available():
            warnings.warn("--peers dme: the dme package is not installed (pip install dme); DME left out",
                          stacklevel=2)
        else:
            for fpb in peers_dme.FRAMES_PER_BIN:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r = peers_dme.dme_drift(sim.locs, frames_per_bin=fpb, pixel_size_nm=px)
                rows.append({"method": "dme", "setting": f"framesperbin={fpb}",
                             "rmse": drift_rmse_nm(r, sim.truth.drift), "seconds": r.seconds})
    if "basdi" in slow_peers:
        window_nm = basdi_peer.window_from_rcc_nm(sim.locs)
        for bf in BASDI_BIN_FRAMES:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = basdi_peer.basdi_drift(sim.locs, bin_frames=bf, max_drift_nm=window_nm)
            rows.append({"method": "basdi", "setting": f"bin_frames={bf}, ±{r.parameters['max_drift_nm']:.0f} nm",
                         "rmse": drift_rmse_nm(r, sim.truth.drift), "seconds": r.seconds})
    return rows


def run_peers(sim, slow_peers: tuple[str, ...] = ()) -> list[dict]:
    """Rows of the peers on `sim`: locan and Picasso when installed, and the slow ones named in `slow_peers`."""
    rows = run_slow_peers(sim, slow_peers)
    if peers_locan.available():  # locan's chunks count localizations: sized here to frames' worth of them
        for frames in peers_locan.CHUNK_FRAMES:
            r = peers_locan.locan_cc(sim.locs, chunk_frames=frames)
            rows.append({"method": "locan-cc", "setting": f"chunk_size={r.parameters['chunk_size']} (~{frames} frames)",
                         "rmse": drift_rmse_nm(r, sim.truth.drift), "seconds": r.seconds})
    if not peers.available():
        return rows
    px = sim.locs.pixel_size_nm
    for seg in PICASSO_RCC_SEGMENTS:
        if sim.locs.frame_count // seg < 4:  # Picasso fits a cubic spline through the segments: it needs 4
            continue
        r = peers.picasso_rcc(sim.locs, segmentation=seg, pixel_size_nm=px)
        rows.append({"method": "picasso-rcc", "setting": f"segmentation={seg}", "rmse": drift_rmse_nm(r, sim.truth.drift),
                     "seconds": r.seconds})
    for seg in PICASSO_AIM_SEGMENTS:
        r = peers.picasso_aim(sim.locs, segmentation=seg, pixel_size_nm=px)
        rows.append({"method": "picasso-aim", "setting": f"segmentation={seg}", "rmse": drift_rmse_nm(r, sim.truth.drift),
                     "seconds": r.seconds})
    return rows


def table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    head = "| " + " | ".join(c[1] for c in columns) + " |\n|" + "---|" * len(columns) + "\n"
    body = "".join("| " + " | ".join(format(r[c[0]], c[2]) if c[2] else str(r[c[0]]) for c in columns) + " |\n"
                   for r in rows)
    return head + body


def plot_rmse_seconds(name: str, rows: list[dict], oracle: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), tight_layout=True)
    for r in rows:
        marker = "o" if r["method"] in OURS else "s"
        ax.scatter(r["seconds"], r["rmse"], marker=marker)
        ax.annotate(f"{r['method']}\n{r['setting'] if r['setting'] != 'defaults' else ''}", (r["seconds"], r["rmse"]),
                    fontsize=6)
    ax.axhline(oracle, color="black", ls="--", lw=0.8, label=f"oracle bound {oracle:.2f} nm")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("seconds")
    ax.set_ylabel("drift RMSE (nm)")
    ax.set_title(name, fontsize=9)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def comparison(quick: bool, out: Path, slow_peers: tuple[str, ...] = ()) -> str:
    text = ["# Every estimator against the peers and the oracle bound (thesis Fig. 5-2 and beyond)\n",
            f"Machine: {machine()}. RMSE: docs/algorithms.md, Accuracy (mean offset removed per axis, per-axis RMS over all frames). Seed {SEED}. Our methods run with their data-derived "
            "defaults; each peer with every segment setting listed (its best is the fair comparison).\n"]
    for n, (name, params) in enumerate(datasets(quick).items()):
        params = dict(params)
        preset = params.pop("preset")
        sim = simulate_preset(preset, rng=SEED, **params)
        oracle = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
        smooth_oracle = None if sim.truth.parameters.get("drift") == "random_walk" else \
            drift_rmse_nm(oracle_drift(sim, prior="smooth"), sim.truth.drift)
        rows = [run_ours(sim, m) for m in OURS] + run_peers(sim, slow_peers)
        rows += [run_ours(sim, "plss", link_radius_nm=r) for r in PLSS_RADII_NM]
        rows.sort(key=lambda r: r["rmse"])
        text.append(f"\n## {name}\n\n{len(sim.locs):,} localizations, {sim.locs.frame_count:,} frames, preset "
                    f"`{preset}` with {params or 'no overrides'}. Oracle bound (sites known, random-walk prior): "
                    f"**{oracle:.2f} nm**" + ("" if smooth_oracle is None else
                                              f"; the same oracle with a smooth (integrated random walk) prior: "
                                              f"**{smooth_oracle:.2f} nm**") + ".\n\n")
        text.append(table(rows, [("method", "method", ""), ("setting", "setting", ""), ("rmse", "RMSE (nm)", ".2f"),
                                 ("seconds", "seconds", ".2f")]))
        png = out / f"rmse_vs_seconds_{n}.png"
        plot_rmse_seconds(name, rows, oracle, png)
        text.append(f"\n![RMSE vs seconds]({png.name})\n")
    text.append(THREE_D_SECTION)
    return "".join(text)


#: The 3D comparison has its own script (benchmarks/three_d.py, a few minutes): linked from comparison.md.
THREE_D_SECTION = """
## 3D (x, y and z)

Every method of ours estimates z on 3D tables; side by side with Picasso AIM in 3D (several segmentations
and search radii), xy and z RMSE, seconds with and without z, and both oracle bounds, on the `storm-3d` and
`dna-paint-3d` presets and the `storm` preset with z: [three_d.md](three_d.md) (`python benchmarks/three_d.py`),
with its RMSE-vs-seconds panel ![3D RMSE vs seconds](three_d_rmse_vs_seconds.png)
"""


def plss_study(quick: bool) -> str:
    text = ["# PLSS versus link radius and on-time (thesis §5-5)\n",
            f"Machine: {machine()}. RMSE: docs/algorithms.md, Accuracy (mean offset removed per axis, per-axis RMS over all frames). Preset `thesis` (random walk 4 nm/frame), seed {SEED}; fraction of correct links "
            "scored against the truth.\n\n"]
    rows = []
    for on_time in (2.0, 5.0, 10.0):
        sim = simulate_preset("thesis", rng=SEED, on_time_frames=on_time, **({"n_frames": 3000} if quick else {}))
        for radius in (10.0, 20.0, 40.0, 80.0):
            r = run_ours(sim, "plss", link_radius_nm=radius)
            links = link_frames(sim.locs.positions_nm(("x", "y")), sim.locs.frame, link_radius_nm=radius)
            score = score_links(links, sim.truth)
            rows.append({"on_time": on_time, "radius": radius, "links": score.n_links,
                         "correct": score.fraction_correct, "rmse": r["rmse"], "seconds": r["seconds"]})
    text.append(table(rows, [("on_time", "on-time (frames)", ".0f"), ("radius", "link radius (nm)", ".0f"),
                             ("links", "links", ",d"), ("correct", "fraction correct", ".3f"),
                             ("rmse", "plss RMSE (nm)", ".1f"), ("seconds", "seconds", ".2f")]))
    return "".join(text)


def controlled_links(sim, fraction_correct: float, rng: np.random.Generator) -> np.ndarray:
    """Links of a chosen correctness: the true consecutive links of each binding event, with a share replaced
    by wrong ones (each from a localization to the nearest localization of another site in the next frame)."""
    from scipy.spatial import cKDTree

    event, frame, site = sim.truth.event, sim.locs.frame, sim.truth.site
    order = np.lexsort((frame, event))
    same = (event[order][1:] == event[order][:-1]) & (frame[order][1:] == frame[order][:-1] + 1)
    correct = np.column_stack([order[:-1][same], order[1:][same]])
    n_wrong = int(round(len(correct) * (1 - fraction_correct)))
    if n_wrong == 0:
        return correct
    xy = sim.locs.positions_nm(("x", "y"))
    spacing = 10 * float(np.ptp(xy, axis=0).max())
    tree = cKDTree(np.column_stack([xy, frame * spacing]))
    sources = rng.choice(np.flatnonzero(frame < frame.max()), size=3 * n_wrong, replace=True)
    _, nbr = tree.query(np.column_stack([xy[sources], (frame[sources] + 1) * spacing]), k=4)
    wrong = []
    for src, candidates in zip(sources, nbr):
        for c in candidates:
            if c < len(frame) and frame[c] == frame[src] + 1 and site[c] != site[src]:
                wrong.append((src, c))
                break
        if len(wrong) == n_wrong:
            break
    keep = rng.permutation(len(correct))[: len(correct) - len(wrong)]
    return np.concatenate([correct[keep], np.array(wrong, dtype=np.int64).reshape(-1, 2)])


def links_study(quick: bool) -> str:
    text = ["# PLSS versus the fraction of correct links (thesis §5-5, Fig. 5-5c)\n",
            f"Machine: {machine()}. RMSE: docs/algorithms.md, Accuracy (mean offset removed per axis, per-axis RMS over all frames). Preset `thesis` (on-time 2 frames), seed {SEED}; links built from the truth "
            "(consecutive frames of one binding event) with a share replaced by wrong links (to the nearest "
            "localization of another site in the next frame), then PLSS identification and smoothing on them. "
            "Wrong links are outliers PLSS does not reject, so a few percent ruin the cumulative sum.\n\n"]
    sim = simulate_preset("thesis", rng=SEED, **({"n_frames": 3000} if quick else {}))
    rng = np.random.default_rng(SEED)
    rows = []
    for fraction in (1.0, 0.99, 0.95, 0.9, 0.8):
        links = controlled_links(sim, fraction, rng)
        score = score_links(links, sim.truth)
        r = run_ours(sim, "plss", links=links, link_radius_nm=1e6)
        rows.append({"target": fraction, "links": score.n_links, "correct": score.fraction_correct,
                     "jaccard": score.jaccard_index, "rmse": r["rmse"]})
    text.append(table(rows, [("target", "target fraction", ".2f"), ("links", "links", ",d"),
                             ("correct", "fraction correct", ".3f"), ("jaccard", "correct / incorrect", ".1f"),
                             ("rmse", "plss RMSE (nm)", ".1f")]))
    return "".join(text)


def smss_complexity(quick: bool) -> str:
    text = ["# SMSS 1D versus 2D as the sample grows more complex (thesis §5-3)\n",
            f"Machine: {machine()}. RMSE: docs/algorithms.md, Accuracy (mean offset removed per axis, per-axis RMS over all frames). Preset `thesis` on a 200 x 200 px field (20 µm, as in thesis Fig. 5-3), random walk "
            f"4 nm/frame, seed {SEED}, number of microtubules varied. e_x, e_y: the likelihood mismatch of eq. 5-1 "
            "(total-variation distance between the 2D shift likelihood marginalised over one axis and the 1D one, "
            "both per localization - a bin's log-likelihood over its number of localizations - at convergence, "
            "averaged over bins; 0 = the projection loses nothing, 2 = disjoint).\n\n"]
    rows = []
    for n_filaments in (10, 20, 30, 40):
        sim = simulate_preset("thesis", rng=SEED, n_filaments=n_filaments, field_nm=20_000.0,
                              **({"n_frames": 2000} if quick else {"n_frames": 5000}))
        one = estimate_drift(sim.locs, method="smss1d")
        two = run_ours(sim, "smss2d")
        rows.append({"n": n_filaments, "locs": len(sim.locs), "rmse1": drift_rmse_nm(one, sim.truth.drift),
                     "rmse2": two["rmse"], "ex": one.diagnostics.e_x, "ey": one.diagnostics.e_y,
                     "s1": one.seconds, "s2": two["seconds"]})
    text.append(table(rows, [("n", "microtubules", "d"), ("locs", "localizations", ",d"),
                             ("rmse1", "smss1d RMSE (nm)", ".1f"), ("rmse2", "smss2d RMSE (nm)", ".1f"),
                             ("ex", "e_x", ".3f"), ("ey", "e_y", ".3f"), ("s1", "smss1d s", ".1f"),
                             ("s2", "smss2d s", ".1f")]))
    return "".join(text)


def scaling(quick: bool) -> str:
    import tracemalloc

    text = ["# Scaling: seconds and peak traced memory per estimator\n",
            f"Machine: {machine()}. RMSE: docs/algorithms.md, Accuracy (mean offset removed per axis, per-axis RMS over all frames). Preset `dna-paint` with n_frames scaled; seconds from an untraced run, memory "
            "the peak of Python-traced allocations (numpy included) during a second, traced run of the same call.\n\n"]
    rows = []
    sizes = (3_000, 30_000) if quick else (3_000, 30_000, 300_000)
    for n_frames in sizes:
        sim = simulate_preset("dna-paint", rng=SEED, n_frames=n_frames)
        methods = SCALING_METHODS if n_frames < 300_000 else SCALING_METHODS_LARGEST
        for method in methods:
            r = run_ours(sim, method)  # timed without tracing (tracemalloc slows allocation-heavy code)
            tracemalloc.start()
            run_ours(sim, method)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            rows.append({"locs": len(sim.locs), "method": method, "seconds": r["seconds"], "peak": peak / 2**20,
                         "rmse": r["rmse"]})
    text.append(table(rows, [("locs", "localizations", ",d"), ("method", "method", ""), ("seconds", "seconds", ".2f"),
                             ("peak", "peak memory (MiB)", ".0f"), ("rmse", "RMSE (nm)", ".2f")]))
    return "".join(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smaller data sets (smoke test)")
    parser.add_argument("--out", default=str(HERE / "results"), help="output folder")
    parser.add_argument("--only", choices=["comparison", "plss", "links", "smss", "scaling", "speed"], default=None,
                        help="one study; 'speed' is benchmarks/speed.py (the interactive-speed targets, run only when "
                             "asked for: python benchmarks/speed.py --help for its options)")
    parser.add_argument("--peers", default="", metavar="NAMES",
                        help=f"comma-separated slow peers to add to the comparison ({', '.join(SLOW_PEERS)}); "
                             "off by default: DME takes 5-22 min and BaSDI about a minute per 100k localizations")
    args = parser.parse_args(argv)
    slow_peers = tuple(p.strip() for p in args.peers.split(",") if p.strip())
    unknown = sorted(set(slow_peers) - set(SLOW_PEERS))
    if unknown:
        parser.error(f"--peers: unknown {unknown}; choose from {', '.join(SLOW_PEERS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.only == "speed":
        import speed

        return speed.main(["--out", str(out / "speed.md")])
    jobs = {"comparison": lambda: comparison(args.quick, out, slow_peers), "plss": lambda: plss_study(args.quick),
            "links": lambda: links_study(args.quick), "smss": lambda: smss_complexity(args.quick),
            "scaling": lambda: scaling(args.quick)}
    for name, job in jobs.items():
        if args.only and name != args.only:
            continue
        start = time.perf_counter()
        text = job()
        flags = (" --quick" if args.quick else "") + (f" --peers {','.join(slow_peers)}" if slow_peers else "")
        (out / f"{name}.md").write_text(text + f"\n_Generated by `benchmarks/run.py{flags}` "
                                        f"in {time.perf_counter() - start:.0f} s._\n")
        print(f"wrote {out / (name + '.md')}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
