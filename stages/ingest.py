"""The ingest stage: a campaign folder validated, read and written to the store's raw layer,
its QA rows and its MCAP archive (``ballast ingest``, the ``ingest-campaign`` flow)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.ingest.campaign import Campaign, read_campaign
from pipeline.ingest.records import IngestError
from schemas.campaign import ManifestError
from stages.errors import StageInputError
from storage.delta import Store
from storage.lock import CampaignBusy, LeaseLost
from storage.mcap_archive import write_archive
from storage.raw import write_campaign


@dataclass(frozen=True)
class IngestSettings:
    """How a campaign is taken in.

    Parameters
    ----------
    strict_qa : bool
        Refuse the campaign (nothing written) when QA finds an error.
    """

    strict_qa: bool = False


@dataclass
class IngestResult:
    """What an ingest wrote: the campaign read, the rows per table, the archive, and which
    files changed since the campaign's previous ingest."""

    campaign: Campaign
    store: str
    written: dict[str, int]
    archive: str
    wrote_archive: bool
    changed_files: list[str] = field(default_factory=list)
    waited: str | None = None

    @property
    def wrote(self) -> bool:
        """Whether anything new reached the store."""
        return any(self.written.values()) or self.wrote_archive

    @property
    def qa_errors(self) -> int:
        """QA findings of severity ``error``."""
        return sum(f.severity == "error" for f in self.campaign.findings)

    def as_json(self) -> dict:
        """The ``ballast ingest --json`` object."""
        c = self.campaign
        return {
            "campaign": c.id,
            "files": [vars(f) for f in c.files],
            "qa": [f.as_dict() for f in c.findings],
            "store": self.store,
            "written": self.written,
            "archive": self.archive,
            "changed_files": self.changed_files,
            "waited": self.waited,
            "input_hash": c.input_hash,
        }


def count_files(folder: Path) -> int:
    """Files the reader will report progress for (the accelerometer files; for a bar)."""
    accel = folder / "accel"
    return sum(1 for p in accel.rglob("*") if p.is_file()) if accel.is_dir() else 0


def ingest(
    store: Store,
    folder: str | Path,
    settings: IngestSettings = IngestSettings(),
    *,
    run_id: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> IngestResult:
    """Read a campaign folder, check it, and write the archive, the raw layer, the QA rows
    and, last, the ``runs`` row that marks the ingest complete.

    Parameters
    ----------
    store : Store
        The store written to (a folder or ``s3://``; the archive goes to its ``files_root``).
    folder : str or Path
        The campaign folder (read only).
    settings : IngestSettings
        See there.
    run_id : str, optional
        The run the rows carry (a new id by default).
    progress : callable, optional
        Called with each file's relative path as it is read.

    Raises
    ------
    StageInputError
        The folder is not a campaign, fails validation (the message names the file, key or
        byte offset), or, with ``strict_qa``, has QA errors; nothing is written.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise StageInputError(f"{folder}: not a folder")
    if not (folder / "campaign.toml").is_file():
        raise StageInputError(f"{folder}: no campaign.toml (not a campaign folder)")
    try:
        campaign = read_campaign(folder, progress=progress)
    except (ManifestError, IngestError) as exc:
        raise StageInputError(str(exc)) from None
    errors = [f for f in campaign.findings if f.severity == "error"]
    if settings.strict_qa and errors:
        lines = "\n".join(f"  - {f.stream}: {f.check}: {f.message}" for f in errors)
        raise StageInputError(f"{folder}: {len(errors)} QA error(s) (strict_qa):\n{lines}")
    # the archive first (a new file named by the input hash, renamed into place when whole):
    # a failure there (encoder, full disk) leaves every table as it was; then the samples beside
    # the previous ingest's, the ``runs`` row ("completed") that commits the run, and the
    # previous samples pruned (storage/raw.py::write_campaign)
    # all under the campaign's writer lease (storage/lock.py): a second ingest of the campaign
    # waits for the first and then writes against what it committed
    try:
        with store.lease(campaign.id) as lease:
            archive, wrote_archive = write_archive(store.files_root, campaign)
            outcome = write_campaign(store, campaign, run_id=run_id, renew=lease.renew)
    except (CampaignBusy, LeaseLost) as exc:
        raise StageInputError(str(exc)) from None
    changed = []
    if outcome.previous_files is not None:
        now = {f.path: f.sha256 for f in campaign.files}
        before = outcome.previous_files
        changed = sorted(p for p in set(now) | set(before) if now.get(p) != before.get(p))
    return IngestResult(
        campaign=campaign,
        store=store.location,
        written=outcome.written,
        archive=str(archive),
        wrote_archive=wrote_archive,
        changed_files=changed,
        waited=_waited(lease),
    )


def _waited(lease) -> str | None:
    """What the ingest waited for, when another writer held the campaign's lease."""
    if lease.waited_for is None:
        return None
    return (
        f"waited {lease.waited_s:.1f} s for another writer of campaign {lease.campaign!r} "
        f"({lease.waited_for.describe()}); wrote against what it committed"
    )
