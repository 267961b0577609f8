"""The ``ballast`` command line (docs/tutorial.md).

Exit status: 0 on success, 2 on bad input (the reason on stderr).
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
    oma,
    physics,
    report,
    sensitivity,
    serve,
)
from ballast.output import InputError
from pipeline.physics.effects import EffectError
from pipeline.physics.trains import TrainError
from schemas.model_spec import ModelFileError
from stages.errors import StageInputError
from storage.raw import NotInStore

BAD_INPUT = (InputError, StageInputError, ModelFileError, EffectError, TrainError, NotInStore)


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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BAD_INPUT as exc:
        print(f"ballast {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
