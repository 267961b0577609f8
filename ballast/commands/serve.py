"""``ballast serve``: serve the Prefect deployments (see :mod:`flows.serve`)."""

from __future__ import annotations

import argparse


def cmd_serve(args: argparse.Namespace) -> int:
    """Serve the deployments until interrupted."""
    from flows.serve import serve

    serve(args.campaigns, args.cron, args.limit)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast serve``."""
    from flows.serve import add_arguments

    p = sub.add_parser("serve", help="serve the Prefect deployments")
    add_arguments(p)
    p.set_defaults(func=cmd_serve)
