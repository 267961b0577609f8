"""Two ``ballast ingest`` processes on one store at once (issue 25): the rounds and their checks,
shared by the folder store's test (``tests/storage/test_concurrent_ingest.py``) and the S3
store's (``tests/flows/test_concurrent_ingest_s3.py``).

Real processes of the real command line, ``ROUNDS`` rounds of each scenario:
- the same campaign twice at once (on a new store, and over a store holding another edit);
- two edits of a campaign started 0.3 s apart, over one store.
After every round each key is in ``raw/accel``, ``raw/laser``, ``qa`` and ``runs`` once, the
latest ``runs`` row has all its samples, and each exit code is 0 (the waiting writer says it
waited) or 2 saying another writer won; never a traceback.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.compute as pc

from pipeline.ingest.campaign import read_campaign
from pipeline.synth.formats import write_miniseed
from storage.delta import Store
from storage.raw import latest_ingest
from tests.support.campaigns import ACCEL_T0

#: rounds of each scenario (the issue's 20; ``$BALLAST_TEST_ROUNDS`` for a shorter trial run)
ROUNDS = int(os.environ.get("BALLAST_TEST_ROUNDS", "20"))
#: the tiny campaign's samples: two chains of 4000, two passages of 3000 and 2500 per laser
N_ACCEL, N_LASER = 8000, 11000
#: the gap between the two edits' starts (the issue's 0.3 s)
STAGGER_S = 0.3


@dataclass
class Tally:
    """What the rounds saw: seconds (in all and per round), exit codes, writers that waited
    or found nothing new."""

    seconds: float = 0.0
    rounds: list[float] = field(default_factory=list)
    exits: list[int] = field(default_factory=list)
    waited: int = 0
    nothing_new: int = 0

    def add(self, results: list[tuple[int, str, str]], seconds: float) -> None:
        self.rounds.append(seconds)
        self.exits += [rc for rc, _, _ in results]
        self.waited += sum("waited" in e for _, _, e in results)
        self.nothing_new += sum("nothing new" in o for _, o, _ in results)

    def line(self, what: str) -> str:
        lost = self.exits.count(2)
        return (
            f"{what}: {len(self.exits)} ingests in {self.seconds:.1f} s, {self.waited} waited, "
            f"{self.nothing_new} nothing new, {lost} exit 2; {self.spread()}"
        )

    def spread(self) -> str:
        """The rounds' seconds: fastest, slowest, the median of the first and the last five
        (a store that slows down with its past shows as a later median above the earlier)."""
        r = self.rounds
        return (
            f"rounds {min(r):.1f} to {max(r):.1f} s, median of the first five "
            f"{np.median(r[:5]):.1f} s, of the last five {np.median(r[-5:]):.1f} s"
        )


def input_hash(folder: Path) -> str:
    """The campaign folder's input hash, as an ingest of it records it."""
    return read_campaign(folder).input_hash


def edit(tiny: Path, dest: Path, seed: int) -> Path:
    """A copy of the tiny campaign whose first chain's counts differ (a new input hash)."""
    shutil.copytree(tiny, dest)
    counts = np.random.default_rng(seed).integers(-2000, 2000, 4000).astype(np.int32)
    write_miniseed(dest / "accel" / "C1.mseed", [("XX.C1.01.HNZ", ACCEL_T0, 200.0, counts)])
    return dest


def start(folder: Path, store: str, env: dict | None = None) -> subprocess.Popen:
    """``ballast ingest FOLDER --store STORE`` in its own process."""
    return subprocess.Popen(
        [sys.executable, "-m", "ballast", "ingest", str(folder), "--store", str(store)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def finish(procs: list[subprocess.Popen]) -> list[tuple[int, str, str]]:
    """Each process's exit code, stdout and stderr."""
    out = []
    for p in procs:
        o, e = p.communicate(timeout=600)
        out.append((p.returncode, o, e))
    return out


def check_exits(results: list[tuple[int, str, str]]) -> None:
    """0, or 2 saying another writer has the campaign; never a traceback; one writer won."""
    for rc, out, err in results:
        assert "Traceback" not in err and "internal error" not in err, err
        if rc == 2:
            assert "another writer" in err, err
        else:
            assert rc == 0, (rc, out, err)
    assert any(rc == 0 for rc, _, _ in results), results


def _check_samples(store: Store, latest: str) -> None:
    """Every sample key once, the latest ingest's samples all there, the others pruned."""
    for kind, n in (("accel", N_ACCEL), ("laser", N_LASER)):
        t = store.read(kind)
        cols = ("stream_id", "t_ns", "input_hash")
        keys = set(zip(*(t[c].to_pylist() for c in cols), strict=True))
        assert len(keys) == t.num_rows, f"{kind}: {t.num_rows - len(keys)} duplicate keys"
        mine = t.filter(pc.field("input_hash") == latest).num_rows
        assert mine == n, f"{kind}: the latest run has {mine} of {n} samples"
        assert set(t["input_hash"].to_pylist()) == {latest}, f"{kind}: not pruned"


def check_store(store: Store) -> str:
    """Every key once; the latest ingest's samples all there; returns its input hash."""
    latest = latest_ingest(store, "tiny")["input_hash"]
    _check_samples(store, latest)
    runs = store.read("runs").to_pylist()
    assert len({(r["run_id"], r["stage"]) for r in runs}) == len(runs)
    hashes = [r["input_hash"] for r in sorted(runs, key=lambda r: r["created_at"])]
    assert all(a != b for a, b in itertools.pairwise(hashes)), hashes
    qa = store.read("qa").to_pylist()
    qa_keys = {(r["input_hash"], r["stream"], r["check"], r["message"]) for r in qa}
    assert len(qa_keys) == len(qa)
    return latest


#: a store for round k: the ``--store`` argument and the Store that reads it
StoreFor = Callable[[int], tuple[str, Callable[[], Store]]]


def same_campaign_rounds(
    tiny: Path, other: Path, store_for: StoreFor, env: dict | None = None
) -> Tally:
    """``ROUNDS`` rounds of two ingests of one campaign at once, each on a new store; every
    other round over a store that holds another edit of the campaign."""
    tally = Tally()
    t0 = time.monotonic()
    for k in range(ROUNDS):
        t = time.monotonic()
        uri, opened = store_for(k)
        if k % 2:
            assert finish([start(other, uri, env)])[0][0] == 0
        results = finish([start(tiny, uri, env), start(tiny, uri, env)])
        check_exits(results)
        assert check_store(opened()) == input_hash(tiny)
        tally.add(results, time.monotonic() - t)
        assert sum("nothing new" in o for _, o, _ in results) <= 1, results
    tally.seconds = time.monotonic() - t0
    return tally


def two_edit_rounds(
    edits: list[Path], uri: str, opened: Callable[[], Store], env: dict | None = None
) -> Tally:
    """``ROUNDS`` rounds over one store: one edit, and 0.3 s later the other."""
    tally = Tally()
    hashes = [input_hash(e) for e in edits]
    t0 = time.monotonic()
    for k in range(ROUNDS):
        t = time.monotonic()
        first, second = edits[k % 2], edits[1 - k % 2]
        p1 = start(first, uri, env)
        time.sleep(STAGGER_S)
        results = finish([p1, start(second, uri, env)])
        check_exits(results)
        latest = check_store(opened())
        tally.add(results, time.monotonic() - t)
        # a writer that waited wrote after the other had committed: its edit is the latest
        waited = [i for i, (rc, _, e) in enumerate(results) if rc == 0 and "waited" in e]
        if len(waited) == 1:
            assert latest == hashes[(k + waited[0]) % 2], (k, results)
        assert latest in hashes
    tally.seconds = time.monotonic() - t0
    return tally
