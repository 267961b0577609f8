"""A store under scheduled runs reads no more per write than a new one (issue 25).

Two edits ingested in turn on the S3 store got slower round after round: every lease added two
commits to the ``_locks`` table and every ingest a few to each sample table and a file to
``runs``, with no checkpoint before Delta's default hundredth commit, so each load replayed,
and each read of ``runs`` opened, more than the one before. These tests fail when that growth
comes back: after many leases and ingests on a folder store, a load of any table replays at
most ``CHECKPOINT_EVERY`` commit files after its latest checkpoint, the lock table's log keeps
no commit files older than its retention, and ``runs`` and ``qa`` hold at most ``COMPACT_AT``
files.
"""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
from deltalake import DeltaTable

from pipeline.ingest.campaign import read_campaign
from storage import lock
from storage.delta import CHECKPOINT_EVERY, COMPACT_AT, Store
from storage.lock import CampaignLease
from storage.raw import write_campaign
from tests.storage.concurrency import check_store, edit, input_hash

#: leases taken and released in turn (each two commits of the lock table)
LEASES = 6 * CHECKPOINT_EVERY
#: ingests of two edits in turn (each a ``runs`` row: past two compactions)
INGESTS = 2 * COMPACT_AT + 3


def replayed(table: Path) -> list[Path]:
    """The commit files a load of a local Delta table reads after its latest checkpoint."""
    log = table / "_delta_log"
    mark = log / "_last_checkpoint"
    last = json.loads(mark.read_text())["version"] if mark.exists() else -1
    return [p for p in log.glob("*.json") if int(p.stem) > last]


def test_a_lease_replays_no_more_log_however_many_leases_came_before(tmp_path):
    root = str(tmp_path / "store")
    table = tmp_path / "store" / "_locks" / "tiny"
    most = 0
    for _ in range(LEASES):
        CampaignLease(root, "tiny", wait_s=0.0).acquire().release()
        most = max(most, len(replayed(table)))
    assert DeltaTable(str(table)).version() == 2 * LEASES
    print(f"{LEASES} leases: at most {most} commit files replayed by a load")
    assert most <= CHECKPOINT_EVERY, most


def test_the_lock_table_deletes_commit_files_past_its_retention(tmp_path, monkeypatch):
    """With no retention, the log holds one checkpoint and the commits since, however many
    leases came before (the real minute spares a reader that found the older checkpoint)."""
    monkeypatch.setitem(lock.LOG_PROPS, "delta.logRetentionDuration", "interval 0 seconds")
    root = str(tmp_path / "store")
    log = tmp_path / "store" / "_locks" / "tiny" / "_delta_log"
    listed = []
    for _ in range(LEASES):
        CampaignLease(root, "tiny", wait_s=0.0).acquire().release()
        listed.append(len(list(log.iterdir())))
    print(f"{LEASES} leases: at most {max(listed[CHECKPOINT_EVERY:])} files in the log")
    assert max(listed[CHECKPOINT_EVERY:]) <= CHECKPOINT_EVERY + 3, listed


def test_a_lock_table_of_an_older_store_gets_the_short_log_from_its_next_lease(tmp_path):
    uri = tmp_path / "store" / "_locks" / "tiny"
    uri.parent.mkdir(parents=True)
    DeltaTable.create(str(uri), pa.schema([("lease", pa.string())]))
    CampaignLease(str(tmp_path / "store"), "tiny").acquire().release()
    conf = DeltaTable(str(uri)).metadata().configuration
    assert {k: conf.get(k) for k in lock.LOG_PROPS} == lock.LOG_PROPS


def test_repeated_ingests_keep_every_table_short_to_load_and_read(tiny_campaign, tmp_path):
    """``INGESTS`` ingests of two edits in turn under the lease, as scheduled runs make them:
    after each, every table (and the lock table) replays at most ``CHECKPOINT_EVERY`` commit
    files, and ``runs`` and ``qa`` hold at most ``COMPACT_AT`` files; the store stays right."""
    edits = [tiny_campaign, edit(tiny_campaign, tmp_path / "edit", 7)]
    campaigns = [read_campaign(e) for e in edits]
    store = Store(tmp_path / "store")
    tables = {t: Path(store.uri(t)) for t in ("accel", "laser", "qa", "runs")}
    tables["_locks"] = tmp_path / "store" / "_locks" / "tiny"
    most, files = dict.fromkeys(tables, 0), dict.fromkeys(("qa", "runs"), 0)
    for k in range(INGESTS):
        with store.lease("tiny") as held:
            write_campaign(store, campaigns[k % 2], renew=held.renew)
        most = {t: max(most[t], len(replayed(p))) for t, p in tables.items()}
        files = {t: max(files[t], len(store.table(t).file_uris())) for t in files}
    print(f"{INGESTS} ingests: commit files replayed at most {most}, files at most {files}")
    assert store.version("runs") > CHECKPOINT_EVERY and len(store.read("runs")) == INGESTS
    assert max(most.values()) <= CHECKPOINT_EVERY, most
    assert max(files.values()) <= COMPACT_AT, files
    assert check_store(store) == input_hash(edits[(INGESTS - 1) % 2])


def test_maintenance_gives_an_older_table_the_checkpoint_interval(tmp_path):
    from storage.delta import TABLES
    from storage.maintenance import maintain

    store = Store(tmp_path)
    Path(store.uri("runs")).parent.mkdir(parents=True)
    DeltaTable.create(store.uri("runs"), TABLES["runs"])  # as tables were made before
    assert "delta.checkpointInterval" not in store.table("runs").metadata().configuration
    maintain(store, ["runs"], vacuum=False)
    conf = store.table("runs").metadata().configuration
    assert conf["delta.checkpointInterval"] == str(CHECKPOINT_EVERY)
