"""Serve the deployments from this process: ``python -m flows.serve`` or ``ballast serve``.

Deployments (``FLOW/NAME``, ``NAME`` = ``ballast``): ``ingest-campaign``, ``identify-modes``,
``update-beam``, ``process-passage``, ``process-campaign``, ``maintain-store``,
``monitor-structure`` (started by each completed ``process-campaign`` run: flows/monitor.py); plus
``process-campaign/watch``, which processes every campaign folder in the watched folder
(``$BALLAST_CAMPAIGNS``, default ``./campaigns``) on a cron schedule (``$BALLAST_WATCH_CRON``,
default every 30 minutes; already processed campaigns cost only their cache look-ups), and a
weekly ``maintain-store`` schedule. Each flow run executes in its own subprocess.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

NAME = "ballast"
WATCH_CRON = "*/30 * * * *"
MAINTAIN_CRON = "0 3 * * 0"


def deployments(campaigns: str | None = None, cron: str | None = None) -> list:
    """The runner deployments this process serves."""
    from prefect.events import DeploymentEventTrigger

    from flows.campaign import process_campaign
    from flows.monitor import TRIGGER, monitor_structure
    from flows.stage_flows import (
        identify_modes,
        ingest_campaign,
        maintain_store,
        process_passage,
        update_beam,
    )

    watched = str(Path(campaigns or os.environ.get("BALLAST_CAMPAIGNS", "campaigns")).resolve())
    cron = cron or os.environ.get("BALLAST_WATCH_CRON", WATCH_CRON)
    return [
        ingest_campaign.to_deployment(NAME),
        identify_modes.to_deployment(NAME),
        update_beam.to_deployment(NAME),
        process_passage.to_deployment(NAME),
        process_campaign.to_deployment(NAME),
        process_campaign.to_deployment("watch", cron=cron, parameters={"campaign_dir": watched}),
        maintain_store.to_deployment(NAME, cron=MAINTAIN_CRON),
        monitor_structure.to_deployment(NAME, triggers=[DeploymentEventTrigger(**TRIGGER)]),
    ]


def serve(campaigns: str | None = None, cron: str | None = None, limit: int | None = None):
    """Serve every deployment until interrupted (``limit``: concurrent flow runs)."""
    from prefect import serve as prefect_serve

    prefect_serve(*deployments(campaigns, cron), limit=limit)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``ballast serve`` and ``python -m flows.serve``."""
    p.add_argument(
        "--campaigns", help="watched folder of campaign folders (default $BALLAST_CAMPAIGNS)"
    )
    p.add_argument("--cron", help=f"schedule of the watch (default {WATCH_CRON!r})")
    p.add_argument("--limit", type=int, help="most flow runs at once (default: no limit)")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m flows.serve``."""
    p = argparse.ArgumentParser(prog="python -m flows.serve", description=__doc__)
    add_arguments(p)
    args = p.parse_args(argv)
    serve(args.campaigns, args.cron, args.limit)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
