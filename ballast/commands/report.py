"""``ballast report CAMPAIGN_ID [--store DIR] --out report.html``: the campaign on one page.

Parse, run the report stage (stages/report.py), print where the page went.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ballast.output import (
    add_store_argument,
    emit_json,
    output_file,
    positive_float,
    progress_bar,
)
from stages.report import ReportSettings, write_report
from storage.delta import Store


def cmd_report(args: argparse.Namespace) -> int:
    """Write the campaign's HTML report."""
    settings = ReportSettings(
        campaign=args.campaign, out=Path(args.out), velocity_step_kmh=args.velocity_step
    )
    with progress_bar(0, "velocity study") as bar:

        def tick(done: int, total: int) -> None:
            bar.total = total
            bar.update(1)

        result = write_report(Store(args.store), settings, progress=tick)
    where = result.path.resolve()
    if args.json:
        emit_json({"campaign": args.campaign, "report": str(where), "bytes": result.bytes})
    else:
        print(f"report of {args.campaign}: {where} ({result.bytes / 1e6:.1f} MB, self-contained)")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast report``."""
    p = sub.add_parser("report", help="the campaign's HTML report (one self-contained file)")
    p.add_argument("campaign")
    add_store_argument(p)
    p.add_argument("--out", type=output_file, required=True, help="report.html")
    p.add_argument(
        "--velocity-step",
        type=positive_float,
        default=5.0,
        help="velocity study step, km/h (default 5)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_report)
