"""``smlm-drift simulate --preset NAME [--param value ...] -o PREFIX``."""

from __future__ import annotations

import argparse
import inspect
import os
import time

from smlm_drift.io._outputs import check_output_paths
from smlm_drift.simulate import PRESETS, preset_parameters, simulate
from smlm_drift.simulate.simulator import simulation_paths


def _simulate_parameters() -> dict[str, inspect.Parameter]:
    return {
        name: p
        for name, p in inspect.signature(simulate).parameters.items()
        if name not in ("rng", "image")
    }


def _parse_value(name: str, text: str, default: object) -> object:
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return text.lower() in ("true", "1", "yes")
        if isinstance(default, int) and not isinstance(default, bool):
            return int(text)
        if isinstance(default, float):
            return float(text)
        if isinstance(default, tuple):
            return tuple(float(v) for v in text.split(","))
        if default is None:
            return float(text) if "." in text else int(text)
    except ValueError:
        raise ValueError(f"--{name.replace('_', '-')}: cannot read {text!r} as {type(default).__name__}") from None
    return text


def run_simulate(args: argparse.Namespace) -> int:
    params = _simulate_parameters()
    overrides = {}
    for name in params:
        value = getattr(args, name, None)
        if value is not None:
            overrides[name] = _parse_value(name, value, params[name].default)
    kwargs = preset_parameters(args.preset, **overrides) if args.preset else {**overrides}
    check_output_paths(simulation_paths(args.output), inputs={})
    if not args.overwrite:
        existing = [p for p in simulation_paths(args.output).values() if os.path.exists(p)]
        if existing:
            raise FileExistsError(f"{existing[0]!r} exists; choose another prefix or pass --overwrite")
    start = time.perf_counter()
    sim = simulate(**kwargs, rng=args.seed)
    paths = sim.write(args.output, overwrite=args.overwrite)
    if not args.quiet:
        print(
            f"simulated {len(sim.locs):,} localizations over {sim.locs.frame_count:,} frames from "
            f"{len(sim.truth.sites_nm):,} sites in {time.perf_counter() - start:.1f} s (seed {args.seed})"
        )
        for kind, path in paths.items():
            print(f"  {kind:6s} {path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    presets = ", ".join(f"{name}" for name in PRESETS)
    parser = subparsers.add_parser(
        "simulate",
        help="simulate localizations with known drift",
        description=(
            "Simulate an SMLM acquisition with known drift. Writes PREFIX_locs.csv (ThunderSTORM, frames from 1, "
            "with the true 'site' and 'event' of each localization), PREFIX_drift.csv (true drift, same frame "
            f"numbering) and PREFIX_sites.csv. Presets: {presets}."
        ),
    )
    parser.add_argument("--preset", choices=sorted(PRESETS), default=None, help="start from a named parameter set")
    parser.add_argument("-o", "--output", required=True, help="output prefix")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--quiet", action="store_true", help="print nothing on success")
    group = parser.add_argument_group("simulation parameters (override the preset; see smlm_drift.simulate)")
    for name, p in _simulate_parameters().items():
        group.add_argument(f"--{name.replace('_', '-')}", dest=name, default=None, metavar=type(p.default).__name__.upper()
                           if p.default is not None else "VALUE", help=f"default {p.default!r}")
    parser.set_defaults(func=run_simulate)
