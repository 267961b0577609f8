"""Two ``ballast ingest`` processes on one store at once (issue 25): the campaign lease.

Real processes of the real command line, 20 rounds of each scenario:
- the same campaign twice at once (on a new store, and over a store holding another edit);
- two edits of a campaign started 0.3 s apart, over one store.
After every round each key is in ``raw/accel``, ``raw/laser``, ``qa`` and ``runs`` once, the
latest ``runs`` row has all its samples, and each exit code is 0 (the waiting writer says it
waited) or 2 saying another writer won; never a traceback.
"""

from __future__ import annotations

import itertools
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pytest

from pipeline.synth.formats import write_miniseed
from storage.delta import Store
from storage.raw import latest_ingest
from tests.support.campaigns import ACCEL_T0

ROUNDS = 20
N_ACCEL, N_LASER = 8000, 11000


def _edit(tiny: Path, dest: Path, seed: int) -> Path:
    """A copy of the tiny campaign whose first chain's counts differ (a new input hash)."""
    shutil.copytree(tiny, dest)
    counts = np.random.default_rng(seed).integers(-2000, 2000, 4000).astype(np.int32)
    write_miniseed(dest / "accel" / "C1.mseed", [("XX.C1.01.HNZ", ACCEL_T0, 200.0, counts)])
    return dest


def _start(folder: Path, store: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ballast", "ingest", str(folder), "--store", str(store)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(procs: list[subprocess.Popen]) -> list[tuple[int, str, str]]:
    out = []
    for p in procs:
        o, e = p.communicate(timeout=300)
        out.append((p.returncode, o, e))
    return out


def _check_exits(results: list[tuple[int, str, str]]) -> None:
    for rc, out, err in results:
        assert "Traceback" not in err and "internal error" not in err, err
        if rc == 2:
            assert "another writer" in err, err
        else:
            assert rc == 0, (rc, out, err)
    assert any(rc == 0 for rc, _, _ in results), results


def _check_store(store_dir: Path) -> str:
    """Every key once; the latest ingest's samples all there; returns its input hash."""
    store = Store(store_dir)
    latest = latest_ingest(store, "tiny")["input_hash"]
    for kind, n in (("accel", N_ACCEL), ("laser", N_LASER)):
        t = store.read(kind)
        keys = set(
            zip(
                t["stream_id"].to_pylist(),
                t["t_ns"].to_pylist(),
                t["input_hash"].to_pylist(),
                strict=True,
            )
        )
        assert len(keys) == t.num_rows, f"{kind}: {t.num_rows - len(keys)} duplicate keys"
        mine = t.filter(pc.field("input_hash") == latest).num_rows
        assert mine == n, f"{kind}: the latest run has {mine} of {n} samples"
        assert set(t["input_hash"].to_pylist()) == {latest}, f"{kind}: not pruned"
    runs = store.read("runs").to_pylist()
    assert len({(r["run_id"], r["stage"]) for r in runs}) == len(runs)
    hashes = [r["input_hash"] for r in sorted(runs, key=lambda r: r["created_at"])]
    assert all(a != b for a, b in itertools.pairwise(hashes)), hashes
    qa = store.read("qa").to_pylist()
    qa_keys = {(r["input_hash"], r["stream"], r["check"], r["message"]) for r in qa}
    assert len(qa_keys) == len(qa)
    return latest


def test_two_ingests_of_one_campaign_at_once(tiny_campaign, tmp_path):
    other = _edit(tiny_campaign, tmp_path / "edit", 7)
    start = time.monotonic()
    waited = 0
    for k in range(ROUNDS):
        store = tmp_path / f"s{k}"
        if k % 2:  # over a store that holds another edit of the campaign
            assert _finish([_start(other, store)])[0][0] == 0
        results = _finish([_start(tiny_campaign, store), _start(tiny_campaign, store)])
        _check_exits(results)
        _check_store(store)
        waited += sum("waited" in e for _, _, e in results)
        nothing = sum("nothing new" in o for _, o, _ in results)
        assert nothing <= 1, [o for _, o, _ in results]
        shutil.rmtree(store)
    print(f"same campaign: {ROUNDS} rounds in {time.monotonic() - start:.1f} s, {waited} waited")


def test_two_edits_ingested_0_3_s_apart(tiny_campaign, tmp_path):
    edits = [tiny_campaign, _edit(tiny_campaign, tmp_path / "edit", 7)]
    store = tmp_path / "store"
    start = time.monotonic()
    for k in range(ROUNDS):
        first, second = edits[k % 2], edits[1 - k % 2]
        p1 = _start(first, store)
        time.sleep(0.3)
        results = _finish([p1, _start(second, store)])
        _check_exits(results)
        _check_store(store)
    print(f"two edits: {ROUNDS} rounds in {time.monotonic() - start:.1f} s")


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
    r = _finish([_start(tiny_campaign, store)])
    assert r[0][0] == 0, r
    _check_store(store)
