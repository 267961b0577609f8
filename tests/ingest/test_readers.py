"""The reader registry (pipeline/ingest/readers.py): a format added from outside the package is
one reader plus its registration, and every file that shapes the data is in the input hash."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.ingest import readers
from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.readers import ReadContext, Reader, reader_for, register_reader
from pipeline.ingest.records import IngestError, ReadResult, Stream

CODE_MAX = 65520


def read_toy(path: Path, ctx: ReadContext) -> ReadResult:
    """A toy laser format: JSON with ``t0_ns``, ``fs_hz``, ``channel`` and ``codes`` (the
    1420's raw codes)."""
    d = json.loads(path.read_text())
    laser_id, range_mm = ctx.lasers[d["channel"]]
    raw = np.asarray(d["codes"], dtype=np.int64)
    n = np.arange(len(raw))
    t_ns = d["t0_ns"] + np.rint(n * 1e9 / d["fs_hz"]).astype(np.int64)
    d_mm = (raw * 102 / CODE_MAX - 1) * range_mm / 100
    status = np.full(len(raw), "ok", dtype=object)
    stream = Stream(
        f"{ctx.rel}#{d['channel']}",
        laser_id,
        "laser",
        t_ns,
        raw,
        d_mm / 1e3,
        status,
        "m",
        float(d["fs_hz"]),
        ctx.rel,
        {"range_mm": range_mm},
    )
    return ReadResult([stream], [])


@pytest.fixture
def toy_reader():
    reader = register_reader(
        Reader("toy", "laser", lambda p: p.name.endswith(".toy.json"), read_toy)
    )
    yield reader
    readers._REGISTERED.remove(reader)


def test_a_format_from_outside_is_one_reader_and_its_registration(tiny_campaign, toy_reader):
    codes = (np.full(2000, 32000) + 50 * np.sin(np.arange(2000) / 40)).astype(int)
    toy = {"t0_ns": 1_620_800_000_000_000_000, "fs_hz": 1000.0, "channel": 1}
    (tiny_campaign / "laser" / "p1.toy.json").write_text(
        json.dumps({**toy, "codes": codes.tolist()})
    )
    toml = tiny_campaign / "campaign.toml"
    toml.write_text(toml.read_text().replace("laser/p1.cbox.bin", "laser/p1.toy.json"))
    (tiny_campaign / "laser" / "p1.cbox.bin").unlink()
    (tiny_campaign / "laser" / "p1.cbox.json").unlink()
    campaign = read_campaign(tiny_campaign)
    assert {f.path: f.kind for f in campaign.files}["laser/p1.toy.json"] == "toy"
    stream = next(s for s in campaign.streams if s.source == "laser/p1.toy.json")
    assert len(stream) == 2000 and stream.sensor_id == "L1"
    assert stream.value[0] == pytest.approx((32000 * 102 / CODE_MAX - 1) * 50 / 100 / 1e3)


def test_a_file_no_reader_takes_is_refused_with_its_name(tmp_path):
    with pytest.raises(IngestError, match=r"p1\.xyz: no laser reader takes this file"):
        reader_for(tmp_path / "p1.xyz", "laser")


def test_the_cbox_sidecar_is_part_of_the_input_hash(tiny_campaign):
    before = read_campaign(tiny_campaign)
    assert "laser/p1.cbox.json" in {f.path for f in before.files}
    sidecar = tiny_campaign / "laser" / "p1.cbox.json"
    meta = json.loads(sidecar.read_text())
    meta["fs_hz"] = 500.0  # the same bytes of samples, half the rate: another record
    sidecar.write_text(json.dumps(meta))
    after = read_campaign(tiny_campaign)
    assert after.input_hash != before.input_hash
