"""Two ``ballast ingest`` processes on one folder store at once (issue 25): the campaign lease.

The rounds and their checks are ``tests/storage/concurrency.py``'s (20 rounds of each
scenario, real processes of the real command line); the same on the S3 store is
``tests/flows/test_concurrent_ingest_s3.py`` (slow). And a holder killed with ``kill -9``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from storage.delta import Store
from tests.storage.concurrency import (
    check_store,
    edit,
    finish,
    same_campaign_rounds,
    start,
    two_edit_rounds,
)


def test_two_ingests_of_one_campaign_at_once(tiny_campaign, tmp_path):
    other = edit(tiny_campaign, tmp_path / "edit", 7)

    def store_for(k: int):
        folder = tmp_path / f"s{k}"
        shutil.rmtree(tmp_path / f"s{k - 1}", ignore_errors=True)
        return str(folder), lambda: Store(folder)

    tally = same_campaign_rounds(tiny_campaign, other, store_for)
    print(tally.line("same campaign, folder store"))


def test_two_edits_ingested_0_3_s_apart(tiny_campaign, tmp_path):
    edits = [tiny_campaign, edit(tiny_campaign, tmp_path / "edit", 7)]
    store = tmp_path / "store"
    tally = two_edit_rounds(edits, str(store), lambda: Store(store))
    print(tally.line("two edits 0.3 s apart, folder store"))


def test_a_killed_holder_frees_the_campaign(tiny_campaign, tmp_path):
    """A lease whose holder process is gone (kill -9) is taken over at once on this host."""
    from storage.lock import CampaignLease

    store = tmp_path / "store"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from storage.lock import CampaignLease; "
            "CampaignLease(sys.argv[1], 'tiny').acquire(); print('held', flush=True); "
            "time.sleep(600)",
            str(store),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    busy = CampaignLease(str(store), "tiny", wait_s=0.5)
    with pytest.raises(Exception, match="being written by another writer"):
        busy.acquire()
    holder.kill()
    holder.wait()
    r = finish([start(tiny_campaign, str(store))])
    assert r[0][0] == 0, r
    assert "waited" not in r[0][2], r  # stale at once: no wait for the dead holder
    check_store(Store(store))
