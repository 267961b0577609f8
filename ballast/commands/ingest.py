"""``ballast ingest CAMPAIGN_DIR [--store DIR] [--json]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ballast.output import InputError, add_store_argument, emit_json, progress_bar
from pipeline.ingest.campaign import Campaign, read_campaign
from pipeline.ingest.records import IngestError
from schemas.campaign import ManifestError
from storage.delta import Store
from storage.mcap_archive import write_archive
from storage.raw import write_campaign

SEVERITY_MARK = {"info": " ", "warning": "!", "error": "x"}


def ingest_folder(store: Store, folder: Path) -> tuple[dict, Campaign, bool]:
    """Read a campaign folder, check it, and write the raw layer and the QA report.

    Returns the ``ballast ingest --json`` object, the campaign read, and whether anything new
    was written.
    """
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder")
    n_files = (
        sum(1 for p in (folder / "accel").rglob("*") if p.is_file())
        if (folder / "accel").is_dir()
        else 0
    )
    try:
        with progress_bar(n_files + 10, "reading") as bar:
            campaign = read_campaign(folder, progress=lambda rel: bar.update(1))
    except (ManifestError, IngestError) as exc:
        raise InputError(str(exc)) from None
    outcome = write_campaign(store, campaign)
    archive, wrote_archive = write_archive(store.root, campaign)
    changed = []
    if outcome.previous_files is not None:
        now = {f.path: f.sha256 for f in campaign.files}
        changed = sorted(
            p
            for p in set(now) | set(outcome.previous_files)
            if now.get(p) != outcome.previous_files.get(p)
        )
    out = {
        "campaign": campaign.id,
        "files": [vars(f) for f in campaign.files],
        "qa": [f.as_dict() for f in campaign.findings],
        "store": str(store.root.resolve()),
        "written": outcome.written,
        "archive": str(archive),
        "changed_files": changed,
        "input_hash": campaign.input_hash,
    }
    return out, campaign, any(outcome.written.values()) or wrote_archive


def cmd_ingest(args: argparse.Namespace) -> int:
    """Read a campaign folder, check it, and write the raw layer and the QA report."""
    store = Store(args.store)
    out, campaign, wrote = ingest_folder(store, Path(args.campaign_dir))
    changed, archive = out["changed_files"], out["archive"]
    if args.json:
        emit_json(out)
        return 0
    print(
        f"campaign {campaign.id}: {len(campaign.files)} files, "
        f"{sum(f.samples for f in campaign.files)} samples -> {store.root}"
    )
    for f in campaign.files:
        print(f"  {f.path:<48} {f.kind:<10} {f.samples:>9} samples")
    print("QA:")
    for q in campaign.findings:
        print(f"  {SEVERITY_MARK[q.severity]} {q.stream}: {q.check}: {q.message}")
    if not wrote:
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
