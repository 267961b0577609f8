"""The campaign lease (storage/lock.py) as docs/operations.md states it: a held lease makes the
next writer wait, then give up naming the holder (exit 2 from ``ballast ingest``, the store
unchanged); a lease past its ``expires`` time is taken over, and its old holder then commits
nothing more; a released lease is free at once. And readers: while two edits are ingested in
turn, every read of a campaign's samples is one whole ingest.

Times are the lease's own settings (0.5 s to 2 s here), with 3 s of slack for a loaded machine
(a Delta metadata commit on a local folder takes some 10 ms to 0.3 s).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pyarrow.compute as pc
import pytest

from pipeline.ingest.campaign import read_campaign
from storage.delta import Store
from storage.lock import CampaignBusy, CampaignLease, LeaseLost
from storage.raw import latest_samples, write_campaign
from tests.storage.concurrency import N_ACCEL, edit
from tests.support.cli import run_ballast

#: seconds a lease operation may take beyond the lease's own times on 2 loaded cores
SLACK_S = 3.0
TABLES = ("accel", "laser", "qa", "runs")


def _holder(store, lease_s: float = 900.0) -> subprocess.Popen:
    """A process that takes the campaign's lease and keeps it (alive, so never stale by pid)."""
    code = (
        "import sys, time; from storage.lock import CampaignLease; "
        "CampaignLease(sys.argv[1], 'tiny', lease_s=float(sys.argv[2])).acquire(); "
        "print('held', flush=True); time.sleep(600)"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(store), str(lease_s)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_held_lease_makes_ingest_wait_then_exit_2_naming_the_holder(tiny_campaign, tmp_path):
    store = tmp_path / "store"
    assert run_ballast("ingest", str(tiny_campaign), "--store", str(store)).returncode == 0
    before = {t: Store(store).version(t) for t in TABLES}
    other = edit(tiny_campaign, tmp_path / "edit", 7)
    holder = _holder(store)
    try:
        env = {**os.environ, "BALLAST_LOCK_WAIT_S": "2"}
        t0 = time.monotonic()
        r = run_ballast("ingest", str(other), "--store", str(store), env=env)
        took = time.monotonic() - t0
    finally:
        holder.kill()
        holder.wait()
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert "campaign 'tiny' is being written by another writer" in r.stderr, r.stderr
    assert f"ingest by pid {holder.pid} on host" in r.stderr and "waited 2 s" in r.stderr
    assert "the store is unchanged by this run" in r.stderr
    assert {t: Store(store).version(t) for t in TABLES} == before
    assert 2.0 <= took, took  # it waited the whole wait before giving up


def test_an_expired_lease_is_taken_over_and_its_holder_commits_nothing_more(
    tiny_campaign, tmp_path
):
    store_dir = tmp_path / "store"
    assert run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir)).returncode == 0
    store = Store(store_dir)
    before = {t: store.version(t) for t in TABLES}
    campaign = read_campaign(edit(tiny_campaign, tmp_path / "edit", 7))
    old = CampaignLease(str(store.root), "tiny", lease_s=1.0).acquire()
    new = CampaignLease(str(store.root), "tiny", wait_s=30.0)
    t0 = time.monotonic()
    new.acquire()  # the holder is alive on this host: only its expiry frees it
    took = time.monotonic() - t0
    assert 1.0 - 0.05 <= took < 1.0 + SLACK_S, took
    assert new.waited_for is not None and new.waited_for.pid == os.getpid()
    with pytest.raises(LeaseLost, match="another writer won"):
        old.renew()
    with pytest.raises(LeaseLost, match="committed nothing more"):
        write_campaign(store, campaign, renew=old.renew)
    assert {t: store.version(t) for t in TABLES} == before
    new.release()


def test_a_busy_lease_gives_up_after_its_wait_and_a_released_one_is_free_at_once(tmp_path):
    root = str(tmp_path / "store")
    held = CampaignLease(root, "tiny").acquire()
    t0 = time.monotonic()
    with pytest.raises(CampaignBusy, match="being written by another writer"):
        CampaignLease(root, "tiny", wait_s=0.5).acquire()
    assert 0.5 <= time.monotonic() - t0 < 0.5 + SLACK_S
    held.release()
    t0 = time.monotonic()
    free = CampaignLease(root, "tiny", wait_s=0.0).acquire()
    assert free.waited_for is None and time.monotonic() - t0 < SLACK_S
    free.release()


def test_readers_see_one_whole_ingest_while_two_edits_are_ingested(tiny_campaign, tmp_path):
    """A writer process ingests two edits in turn (6 ingests); this process reads the
    campaign's samples all the while: every read is all 8000 samples of one ingest."""
    store_dir = tmp_path / "store"
    other = edit(tiny_campaign, tmp_path / "edit", 7)
    assert run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir)).returncode == 0
    loop = (
        "import subprocess, sys\n"
        "for k in range(6):\n"
        "    folder = sys.argv[2 + k % 2]\n"
        "    cmd = [sys.executable, '-m', 'ballast', 'ingest', folder, '--store', sys.argv[1]]\n"
        "    assert subprocess.run(cmd, capture_output=True).returncode == 0\n"
    )
    cmd = [sys.executable, "-c", loop, str(store_dir), str(other), str(tiny_campaign)]
    writer = subprocess.Popen(cmd)
    store, reads, seen = Store(store_dir), 0, set()
    while writer.poll() is None:
        rows = latest_samples(store, "accel", "tiny")
        hashes = set(pc.unique(rows["input_hash"]).to_pylist())
        assert rows.num_rows == N_ACCEL and len(hashes) == 1, (rows.num_rows, hashes)
        reads, seen = reads + 1, seen | hashes
    assert writer.returncode == 0
    print(f"{reads} reads during 6 ingests, {len(seen)} ingests seen, each whole")
    assert reads >= 6 and len(seen) == 2, (reads, seen)


def test_the_lease_and_wait_times_come_from_the_environment():
    """900 s and 600 s unless ``$BALLAST_LEASE_S`` and ``$BALLAST_LOCK_WAIT_S`` say otherwise."""
    code = "from storage import lock; print(lock.LEASE_S, lock.WAIT_S)"
    env = {k: v for k, v in os.environ.items() if not k.startswith("BALLAST_L")}
    default = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert default.stdout.split() == ["900.0", "600.0"], default.stderr
    env |= {"BALLAST_LEASE_S": "30", "BALLAST_LOCK_WAIT_S": "5"}
    moved = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert moved.stdout.split() == ["30.0", "5.0"], moved.stderr
