"""Issue 25: a 2 GiB sparse file is refused in under 10 s and 200 MB.

The issue measured 206 s and 2.4 GB for a miniSEED file: obspy decoded the whole file (zeros
after the last record) before the record headers were checked. The reader now checks every
record header from a read-only map of the file first, so the refusal names the byte offset
where the file stops being miniSEED. A C-Box capture with no preamble and a sensorTOOL CSV with
a NUL byte (10 s and 2.2 GB, 22 s and 4.3 GB before) are found in 4 MiB chunks, a sparse
file's holes skipped, before the whole file is read. A valid C-Box capture followed by a
2 GiB hole (accepted with a "skipped bytes" warning at about 2 GB before) is refused from the
file's extents (``SEEK_HOLE``), naming the byte offset where the hole starts. Measured on the real command line in a child process: wall time, and the
child's peak resident memory from ``os.wait4`` (that child's own ``ru_maxrss``, not any other
child's). The command line's imports alone take about 155 MB.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.ingest.cbox import MAX_PACKET
from pipeline.ingest.records import first_hole, first_offset
from storage.delta import Store
from tests.support.cli import run_ballast

GIB = 2**30
#: the issue's limits for the refusal of a 2 GiB file
LIMIT_S, LIMIT_MB = 10.0, 200.0
TABLES = ("accel", "laser", "qa", "runs")


#: run by a fresh interpreter between the test and the command line: a child forked from the
#: test process would count the test process's own pages (its imports) in its peak RSS until
#: it execs, so the measuring parent is a small process of its own
MEASURE = """
import json, os, subprocess, sys, time
start = time.monotonic()
with open(sys.argv[1], "w") as err:
    proc = subprocess.Popen(sys.argv[2:], stdout=subprocess.DEVNULL, stderr=err)
    _, status, usage = os.wait4(proc.pid, 0)
wall = time.monotonic() - start
code = os.waitstatus_to_exitcode(status)
print(json.dumps({"rc": code, "wall_s": wall, "rss_mb": usage.ru_maxrss / 1024}))
"""


def _measured_ingest(folder: Path, store: Path, out: Path) -> tuple[int, str, float, float]:
    """``ballast ingest`` in a child: exit code, stderr, wall seconds, peak RSS in MB."""
    cmd = [sys.executable, "-m", "ballast", "ingest", str(folder), "--store", str(store)]
    err_path = out / "stderr.txt"
    run = subprocess.run(
        [sys.executable, "-c", MEASURE, str(err_path), *cmd],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    m = json.loads(run.stdout)
    return m["rc"], err_path.read_text(), m["wall_s"], m["rss_mb"]


@pytest.mark.parametrize(
    ("rel", "keep", "message"),
    [
        ("accel/C1.mseed", True, "accel/C1.mseed: byte offset 10240: not a miniSEED record header"),
        ("accel/C1.mseed", False, "accel/C1.mseed: byte offset 0: not a miniSEED record header"),
        (
            "laser/p1.cbox.bin",
            False,
            f"laser/p1.cbox.bin: no C-Box packet found in {2 * GIB} bytes",
        ),
        (
            "laser/p1.cbox.bin",
            True,
            "laser/p1.cbox.bin: byte offset {hole}: a hole (zeros, no data on disk) of {rest} "
            "bytes to the end of the file, longer than any C-Box packet",
        ),
        ("laser/p2.csv", True, "laser/p2.csv: not text: a NUL byte at byte offset {size}"),
    ],
    ids=[
        "mseed-records-then-a-hole",
        "mseed-all-hole",
        "cbox-all-hole",
        "cbox-capture-then-a-hole",
        "csv-rows-then-a-hole",
    ],
)
def test_a_2_gib_sparse_file_is_refused_fast_and_small(tiny_campaign, tmp_path, rel, keep, message):
    store = tmp_path / "store"
    assert run_ballast("ingest", str(tiny_campaign), "--store", str(store)).returncode == 0
    before = {t: Store(store).version(t) for t in TABLES}
    path = tiny_campaign / rel
    size = path.stat().st_size if keep else 0
    if not keep:
        path.write_bytes(b"")
    os.truncate(path, 2 * GIB)  # the rest a hole: no disk used, zeros when read
    block = path.stat().st_blksize  # the hole starts at the block after the data
    hole = -(-size // block) * block
    rc, err, wall, rss_mb = _measured_ingest(tiny_campaign, store, tmp_path)
    print(f"2 GiB sparse {rel} ({size} bytes kept): refused in {wall:.2f} s, {rss_mb:.0f} MB")
    assert rc == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert message.format(size=size, hole=hole, rest=2 * GIB - hole) in err, err
    assert wall < LIMIT_S and rss_mb < LIMIT_MB, (wall, rss_mb)
    assert {t: Store(store).version(t) for t in TABLES} == before


def test_first_offset_across_chunks_and_holes(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"a" * 10 + b"SAEM")
    assert {first_offset(path, "f", b"SAEM", chunk=c) for c in (1, 2, 3, 5, 11, 13, 99)} == {10}
    assert first_offset(path, "f", b"\0") == -1
    with path.open("wb") as f:  # data, a 3 MiB hole, data
        f.write(b"zz")
        f.seek(3 * 2**20)
        f.write(b"qqSAEM")
    assert first_offset(path, "f", b"SAEM") == 3 * 2**20 + 2
    assert first_offset(path, "f", b"\0") == 2  # the hole reads as zeros
    os.truncate(path, 2**30)  # a hole to the end
    assert first_offset(path, "f", b"MEAS") == -1


def test_first_hole_finds_the_first_long_hole_by_extents(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"x" * 10)
    assert first_hole(path, "f", 1) is None  # no hole (the end of a file is none)
    with path.open("wb") as f:  # data, a 1 MiB hole, data, a 64 MiB hole, data
        f.write(b"a")
        f.seek(2**20)
        f.write(b"b")
        f.seek(2**20 + 2**26)
        f.write(b"c")
    block = path.stat().st_blksize
    assert first_hole(path, "f", 1) == (block, 2**20)
    assert first_hole(path, "f", MAX_PACKET + 1) == (2**20 + block, 2**20 + 2**26)
    os.truncate(path, 2**30)
    size = 2**20 + 2**26 + block
    assert first_hole(path, "f", 2**27) == (size, 2**30)  # to the end of the file
