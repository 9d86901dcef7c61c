"""Entry point of ``smlm-drift``: one subcommand per task, one-line errors, no tracebacks."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

#: Modules that each add their subcommands with ``register(subparsers)``.
COMMAND_MODULES = (
    "smlm_drift.cli.io_commands",
    "smlm_drift.cli.simulate_command",
    "smlm_drift.cli.estimate_commands",
    "smlm_drift.cli.batch_command",
)


def build_parser() -> argparse.ArgumentParser:
    from smlm_drift import __version__

    parser = argparse.ArgumentParser(
        prog="smlm-drift",
        description="Drift estimation and correction for single-molecule localization microscopy.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
    print(f"smlm-drift: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if extra and not getattr(args, "accepts_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    warnings.showwarning = _show_warning
    # our own deprecations (renamed options) are for the user of the command line
    warnings.filterwarnings("default", category=DeprecationWarning, module=r"smlm_drift\.")
    try:
        if getattr(args, "accepts_extra", False):
            return int(args.func(args, extra) or 0)
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("smlm-drift: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, KeyError, TypeError) as exc:
        message = str(exc).strip() or type(exc).__name__
        print(f"smlm-drift: error: {message}", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - the command line never shows a traceback unless asked
        if os.environ.get("SMLM_DRIFT_DEBUG"):
            raise
        print(
            f"smlm-drift: internal error ({type(exc).__name__}: {exc}); please report it, with SMLM_DRIFT_DEBUG=1 "
            "set for the traceback",
            file=sys.stderr,
        )
        return 3


if __name__ == "__main__":
    sys.exit(main())
