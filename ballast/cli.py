"""The ``ballast`` command line (docs/tutorial.md).

Exit status: 0 on success, 2 on bad input or an environment that refuses the work (a store
path that is a file, a read-only store, a full disk, a file name too long: the reason on
stderr, naming the file or key), 1 on an internal error (a one-line message on stderr, the
traceback in a log file whose path it gives). No command prints a raw traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ballast import __version__
from ballast.output import (
    InputError,
    check_store,
    describe_os_error,
    os_errno,
    write_crash_log,
)
from stages.errors import StageInputError
from storage.delta import StoreDamaged, default_root
from storage.raw import NotInStore

#: the modules of ``ballast.commands`` whose ``add_parsers`` build the command line
MODULES = ("demo", "ingest", "oma", "calibrate", "sensitivity", "physics", "serve", "report")
MODULES += ("monitor",)
#: a command's own module: only it is imported to run the command (``ballast ingest`` starts
#: in about a second instead of three); other commands and ``--help`` build the whole parser
COMMAND_MODULE = {
    "demo": "demo",
    "ingest": "ingest",
    "oma": "oma",
    "update-beam": "oma",
    "calibrate": "calibrate",
    "simulate": "calibrate",
    "sensitivity": "sensitivity",
    "serve": "serve",
    "report": "report",
    "monitor": "monitor",
}
#: bad-input errors of modules imported only by some commands: (module, class)
_LAZY_BAD_INPUT = (
    ("schemas.model_spec", "ModelFileError"),
    ("pipeline.physics.effects", "EffectError"),
    ("pipeline.physics.trains", "TrainError"),
    ("pipeline.calibration.fit", "ResponseNotFinite"),
)


def bad_input() -> tuple[type[BaseException], ...]:
    """The known bad-input errors (exit 2) among the modules this run imported: an error
    class whose module was never imported cannot have been raised."""
    lazy = tuple(getattr(sys.modules[m], c) for m, c in _LAZY_BAD_INPUT if m in sys.modules)
    return (InputError, StageInputError, NotInStore, StoreDamaged, *lazy)


def __getattr__(name: str):
    """``BAD_INPUT``: every bad-input error class (their modules imported)."""
    if name == "BAD_INPUT":
        for module, _ in _LAZY_BAD_INPUT:
            importlib.import_module(module)
        return bad_input()
    raise AttributeError(name)


#: commands that write to the store (checked writable before any work starts)
WRITES_STORE = frozenset(
    {"ingest", "oma", "update-beam", "calibrate", "sensitivity", "diagnose", "ledger", "monitor"}
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: every subcommand, or only those of ``command``'s module."""
    parser = argparse.ArgumentParser(
        prog="ballast",
        description="Railway-bridge field campaigns to calibrated, explainable models.",
    )
    parser.add_argument("--version", action="version", version=f"ballast {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    names = (COMMAND_MODULE[command],) if command in COMMAND_MODULE else MODULES
    for module in names:
        importlib.import_module(f"ballast.commands.{module}").add_parsers(sub)
    return parser


def run(args: argparse.Namespace) -> int:
    """The command's function, after the cheap checks of its store."""
    if hasattr(args, "store"):
        check_store(args.store, writes=args.command in WRITES_STORE)
    return int(args.func(args) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (every error goes through here)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(first).parse_args(argv)
    name = f"ballast {args.command}"
    try:
        return run(args)
    except KeyboardInterrupt:
        print(f"{name}: interrupted (what was committed stays; re-run to finish)", file=sys.stderr)
        return 130
    except Exception as exc:
        if isinstance(exc, bad_input()):
            print(f"{name}: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError) or os_errno(exc) is not None:  # Delta quotes the errno
            where = args.store or default_root() if hasattr(args, "store") else None
            print(f"{name}: error: {describe_os_error(exc, where)}", file=sys.stderr)
            return 2
        log = write_crash_log(name, argv)
        text = str(exc).splitlines()[0][:300] if str(exc) else ""
        print(
            f"{name}: internal error: {type(exc).__name__}: {text}\n"
            f"  this is a bug in ballast, not in your input; the traceback is in {log}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
