"""Entry point of ``smlm-drift``: one subcommand per task, one-line errors, no tracebacks."""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

#: Modules that each add their subcommands with ``register(subparsers)``.
COMMAND_MODULES = ("smlm_drift.cli.io_commands", "smlm_drift.cli.simulate_command")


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
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    warnings.showwarning = _show_warning
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("smlm-drift: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, KeyError, TypeError) as exc:
        message = str(exc).strip() or type(exc).__name__
        print(f"smlm-drift: error: {message}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
