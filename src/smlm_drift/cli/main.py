"""Entry point of ``smlm-drift``: one subcommand per task, one-line errors, no tracebacks.

Exit codes: 0 success; 1 an error the user can fix (our error types, a
parameter check's ``ValueError``, an I/O error, not enough memory); 2 a usage
error (argparse); 3 a bug in this package (any other exception: the message
asks for a report and says how to get the traceback); 130 Ctrl-C; 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
import warnings

#: Modules that each add their subcommands with ``register(subparsers)``.
COMMAND_MODULES = (
    "smlm_drift.cli.io_commands",
    "smlm_drift.cli.simulate_command",
    "smlm_drift.cli.estimate_commands",
    "smlm_drift.cli.batch_command",
)
#: Set this environment variable to see the traceback of an internal error.
DEBUG_VARIABLE = "SMLM_DRIFT_DEBUG"
#: Errors a user can fix: shown as one line, exit code 1.  ``ValueError`` covers our
#: ``LocalizationFileError``, ``DriftFileError``, ``DriftCoverageError`` and parameter checks;
#: ``OSError`` covers ``OverwriteError``, ``OutputPathError`` and the system's I/O errors.
USER_ERRORS = (ValueError, OSError)
EXIT_USER_ERROR = 1
EXIT_BUG = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so that writers remove their temporaries on the way out."""


class HelpOnDemandParser(argparse.ArgumentParser):
    """An argument parser whose ``description`` may be a function, called when the help is shown: the help
    of ``estimate`` lists every method's options, which would import every method on each start-up."""

    def format_help(self) -> str:
        if callable(self.description):
            self.description = self.description()
        return super().format_help()


def build_parser() -> argparse.ArgumentParser:
    from smlm_drift import __version__

    parser = HelpOnDemandParser(
        prog="smlm-drift",
        description="Drift estimation and correction for single-molecule localization microscopy.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")  # subcommands: the same parser class
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


#: Warnings of one kind (the same text but for its numbers: one check on many segments) printed per command; the
#: others are counted in one line at the end (DCC with 1-frame segments printed 71 merge warnings).
WARNINGS_PER_KIND = 3


class _WarningPrinter:
    """``warnings.showwarning`` of a command: each warning on one line, at most ``WARNINGS_PER_KIND`` of a kind."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}

    def __call__(self, message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        from smlm_drift.estimators.common.messages import warning_kind

        kind = warning_kind(str(message))
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if self.counts[kind] <= WARNINGS_PER_KIND:
            print(f"smlm-drift: warning: {message}", file=sys.stderr)

    def print_counts(self) -> None:
        """One line per kind of which more were raised than printed."""
        for kind, count in self.counts.items():
            if count > WARNINGS_PER_KIND:
                shown = kind if len(kind) <= 80 else kind[:77] + "..."
                print(f"smlm-drift: warning: ... and {count - WARNINGS_PER_KIND:,} more like that ({shown!r}, "
                      "# standing for their numbers)", file=sys.stderr)


def _terminate(signum, frame):  # noqa: ANN001
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """Run one ``smlm-drift`` command; returns the exit code (see the module docstring)."""
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main_thread else None
    shown = warnings.showwarning
    try:
        return _run(argv)
    except KeyboardInterrupt:
        print("smlm-drift: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        print("smlm-drift: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    finally:
        warnings.showwarning = shown
        if in_main_thread:  # None: the previous handler was not set from Python
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if extra and not getattr(args, "accepts_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    printer = _WarningPrinter()
    warnings.showwarning = printer
    # our own deprecations (renamed options) are for the user of the command line
    warnings.filterwarnings("default", category=DeprecationWarning, module=r"smlm_drift\.")
    try:
        if getattr(args, "accepts_extra", False):
            return int(args.func(args, extra) or 0)
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader of our output went away (``smlm-drift info FILE | head``): no error to report; the
        # interpreter's flush of stdout at exit must not fail again (Python's documented recipe)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_USER_ERROR
    except USER_ERRORS as exc:
        message = str(exc).strip() or type(exc).__name__
        print(f"smlm-drift: error: {message}", file=sys.stderr)
        return EXIT_USER_ERROR
    except MemoryError:
        print(
            f"smlm-drift: error: not enough memory to run {args.command!r} on this input; free memory, or work "
            "on a part of the file (fewer frames or a smaller region)",
            file=sys.stderr,
        )
        return EXIT_USER_ERROR
    except Exception as exc:  # noqa: BLE001 - any other exception is a bug: say so, no traceback unless asked
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(
            f"smlm-drift: internal error, a bug in smlm-drift ({type(exc).__name__}: {exc}); please report it "
            f"with the traceback, which {DEBUG_VARIABLE}=1 shows",
            file=sys.stderr,
        )
        return EXIT_BUG
    finally:
        printer.print_counts()


if __name__ == "__main__":
    sys.exit(main())
