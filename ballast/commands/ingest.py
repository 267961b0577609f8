"""``ballast ingest CAMPAIGN_DIR [--store DIR] [--json]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ballast.output import add_store_argument, emit_json, progress_bar
from stages.ingest import IngestResult, count_files, ingest
from storage.delta import Store

SEVERITY_MARK = {"info": " ", "warning": "!", "error": "x"}


def ingest_folder(store: Store, folder: Path) -> IngestResult:
    """The ingest stage (:func:`stages.ingest.ingest`) with a progress bar on stderr."""
    with progress_bar(count_files(folder) + 10, "reading") as bar:
        return ingest(store, folder, progress=lambda rel: bar.update(1))


def cmd_ingest(args: argparse.Namespace) -> int:
    """Read a campaign folder, check it, and write the raw layer and the QA report."""
    store = Store(args.store)
    result = ingest_folder(store, Path(args.campaign_dir))
    campaign, changed, archive = result.campaign, result.changed_files, result.archive
    if result.waited:
        print(f"ballast ingest: {result.waited}", file=sys.stderr)
    if args.json:
        emit_json(result.as_json())
        return 0
    print(
        f"campaign {campaign.id}: {len(campaign.files)} files, "
        f"{sum(f.samples for f in campaign.files)} samples -> {result.store}"
    )
    for f in campaign.files:
        print(f"  {f.path:<48} {f.kind:<10} {f.samples:>9} samples")
    print("QA:")
    for q in campaign.findings:
        print(f"  {SEVERITY_MARK[q.severity]} {q.stream}: {q.check}: {q.message}")
    if not result.wrote:
        print("nothing new: these inputs are already in the store")
    elif changed:
        print(
            f"changed since the last ingest: {', '.join(changed)} "
            "(a new version; the old one stays readable)"
        )
    print(f"archive: {archive}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast ingest``."""
    p = sub.add_parser("ingest", help="ingest a campaign folder into the store")
    p.add_argument("campaign_dir", help="the campaign folder (read only)")
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_ingest)
