"""Cancel latency of every estimator in every phase: how long a run goes on after Cancel.

    .venv/bin/python benchmarks/cancel_latency.py [--preset thesis] [--out benchmarks/results/cancel_latency.md]

The Drift correction widget is idle the moment Cancel is pressed; the worker thread stops at the estimator's
next checkpoint, where the progress callback raises.  For each method: one full run records its phases and
when each began; then, for each kind of phase (iteration numbers dropped), a second run is cancelled in the
middle of that phase's first occurrence by a timer thread.  Measured: from the cancel to the checkpoint that
raised, and to the end of the call (what the worker thread still does after the checkpoint, e.g. waiting for
running correlation batches).
"""

from __future__ import annotations

import argparse
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path


class Stop(Exception):
    pass


@dataclass
class Latency:
    method: str
    phase: str
    stopped_in: str
    to_checkpoint_s: float
    to_end_s: float


def _kind(phase: str) -> str:
    return re.sub(r"\d+ of \d+", "k of n", phase)


#: Rows beyond the methods: `auto` with the split-half error estimate and its combination of two candidates
#: (what ``--report`` and the widget's error-estimate box run).
EXTRA_RUNS = {"auto (quality)": {"method": "auto", "quality": True}}
#: The issue's target for every method and phase (seconds from Cancel to the end of the call).
TARGET_S = 0.5


def _call(locs, run: str, progress) -> None:
    from smlm_drift.estimators import estimate_drift

    estimate_drift(locs, **EXTRA_RUNS.get(run, {"method": run}), progress=progress)


def _phases(locs, method: str) -> tuple[list[tuple[str, float, float]], float]:
    """(phase, start s, duration s) of each distinct phase kind's first occurrence, and the run's seconds."""
    marks: list[tuple[str, float]] = []
    start = time.perf_counter()
    _call(locs, method, lambda d, t, phase: marks.append((phase, time.perf_counter())))
    total = time.perf_counter() - start
    seen: dict[str, tuple[str, float, float]] = {}
    for n, (phase, at) in enumerate(marks):
        if _kind(phase) in seen:
            continue
        end = next((t for p, t in marks[n + 1:] if p != phase), start + total)
        seen[_kind(phase)] = (phase, at - start, end - at)
    return list(seen.values()), total


def _cancel_in(locs, method: str, phase: str, at_s: float) -> Latency:
    """Cancel after `at_s` seconds (meant to fall in `phase`); "cancelled in" is the phase the run was really in
    (the last one reported before the cancel), so a run slower or faster than the first one is reported as it
    went."""

    flag = threading.Event()
    current: list[str] = ["(before the first checkpoint)"]
    cancelled: list[tuple[str, float]] = []
    stopped: list[tuple[str, float]] = []

    def progress(done, total, phase_now):
        if flag.is_set():
            stopped.append((phase_now, time.perf_counter()))
            raise Stop
        current[0] = phase_now

    def cancel():
        cancelled.append((current[0], time.perf_counter()))
        flag.set()

    timer = threading.Timer(at_s, cancel)
    timer.start()
    try:
        _call(locs, method, progress)
    except Stop:
        pass
    end = time.perf_counter()
    timer.cancel()
    if not cancelled:
        return Latency(method, f"({phase}: finished before the cancel)", "", float("nan"), float("nan"))
    in_phase, at = cancelled[0]
    if not stopped:  # no checkpoint after the cancel: the run went on to its end (its result is dropped)
        return Latency(method, in_phase, "(no later checkpoint: ran to the end)", float("nan"), end - at)
    return Latency(method, in_phase, stopped[0][0], stopped[0][1] - at, end - at)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="thesis")
    parser.add_argument("--out", default="benchmarks/results/cancel_latency.md")
    parser.add_argument("--methods", nargs="*", default=None)
    args = parser.parse_args()
    from smlm_drift.estimators import METHODS
    from smlm_drift.simulate import simulate_preset

    locs = simulate_preset(args.preset, rng=1).locs
    rows: list[Latency] = []
    totals: dict[str, float] = {}
    for method in args.methods or [*sorted(METHODS), *EXTRA_RUNS]:
        _phases(locs, method)  # compiles the numba kernels, so the timed runs are alike
        phases, totals[method] = _phases(locs, method)
        for phase, start, duration in phases:
            rows.append(_cancel_in(locs, method, phase, start + duration / 2))
            print(f"{method:12s} {phase[:70]:70s} checkpoint {rows[-1].to_checkpoint_s:7.3f} s "
                  f"end {rows[-1].to_end_s:7.3f} s", flush=True)
    lines = [
        f"# Cancel latency per method and phase ({args.preset} preset, {len(locs):,} localizations)",
        "",
        "`.venv/bin/python benchmarks/cancel_latency.py` (2 shared cores; seconds vary run to run). Cancel in the",
        "middle of each kind of phase; *to checkpoint*: until the progress callback was next called (and",
        "raised); *to end*: until the estimator call returned. The widget itself is idle at once.",
        "",
        "| method | full run (s) | cancelled in | stopped at | to checkpoint (s) | to end (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r.method} | {totals[r.method]:.1f} | {r.phase} | {r.stopped_in} | {r.to_checkpoint_s:.3f} | "
                     f"{r.to_end_s:.3f} |")
    ends = [r.to_end_s for r in rows if r.to_end_s == r.to_end_s]
    lines += ["", f"Longest from Cancel to the end of the call: **{max(ends):.3f} s** over {len(ends)} cancelled runs "
              f"(target ≤ {TARGET_S} s); runs past the target: {sum(e > TARGET_S for e in ends)}."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
