"""The ``ballast`` command line (docs/tutorial.md).

Exit status: 0 on success, 2 on bad input or an environment that refuses the work (a store
path that is a file, a read-only store, a full disk, a file name too long: the reason on
stderr, naming the file or key), 1 on an internal error (a one-line message on stderr, the
traceback in a log file whose path it gives). No command prints a raw traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ballast import __version__
from ballast.commands import (
    calibrate,
    demo,
    ingest,
    monitor,
    oma,
    physics,
    report,
    sensitivity,
    serve,
)
from ballast.output import (
    InputError,
    check_store,
    describe_os_error,
    os_errno,
    write_crash_log,
)
from pipeline.calibration.fit import ResponseNotFinite
from pipeline.physics.effects import EffectError
from pipeline.physics.trains import TrainError
from schemas.model_spec import ModelFileError
from stages.errors import StageInputError
from storage.delta import default_root
from storage.raw import NotInStore

BAD_INPUT = (
    InputError,
    StageInputError,
    ModelFileError,
    EffectError,
    TrainError,
    NotInStore,
    ResponseNotFinite,
)

#: commands that write to the store (checked writable before any work starts)
WRITES_STORE = frozenset(
    {"ingest", "oma", "update-beam", "calibrate", "sensitivity", "diagnose", "ledger", "monitor"}
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="ballast",
        description="Railway-bridge field campaigns to calibrated, explainable models.",
    )
    parser.add_argument("--version", action="version", version=f"ballast {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo.add_parsers(sub)
    ingest.add_parsers(sub)
    oma.add_parsers(sub)
    calibrate.add_parsers(sub)
    sensitivity.add_parsers(sub)
    physics.add_parsers(sub)
    serve.add_parsers(sub)
    report.add_parsers(sub)
    monitor.add_parsers(sub)
    return parser


def run(args: argparse.Namespace) -> int:
    """The command's function, after the cheap checks of its store."""
    if hasattr(args, "store"):
        check_store(args.store, writes=args.command in WRITES_STORE)
    return int(args.func(args) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (every error goes through here)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    name = f"ballast {args.command}"
    try:
        return run(args)
    except BAD_INPUT as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted (what was committed stays; re-run to finish)", file=sys.stderr)
        return 130
    except Exception as exc:
        if isinstance(exc, OSError) or os_errno(exc) is not None:  # Delta quotes the errno
            where = args.store or default_root() if hasattr(args, "store") else None
            print(f"{name}: error: {describe_os_error(exc, where)}", file=sys.stderr)
            return 2
        log = write_crash_log(name, argv if argv is not None else sys.argv[1:])
        text = str(exc).splitlines()[0][:300] if str(exc) else ""
        print(
            f"{name}: internal error: {type(exc).__name__}: {text}\n"
            f"  this is a bug in ballast, not in your input; the traceback is in {log}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
