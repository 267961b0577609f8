"""Issue 25: inputs that used to give silent wrong results are named (file, sensor, time)."""

from __future__ import annotations

import numpy as np
import pyarrow.compute as pc
from obspy import Stream as ObsStream
from obspy import Trace, UTCDateTime

from storage.delta import Store
from tests.support.campaigns import ACCEL_T0
from tests.support.cli import run_ballast

TABLES = ("accel", "laser", "qa", "runs")


def _float32_chain(path, nan_at: int, inf_at: int) -> None:
    """accel/C1.mseed rewritten as FLOAT32 records with a NaN and a +inf sample."""
    data = np.random.default_rng(3).normal(0, 500, 4000).astype(np.float32)
    data[nan_at], data[inf_at] = np.nan, np.inf
    tr = Trace(
        data,
        header={
            "network": "XX",
            "station": "C1",
            "location": "01",
            "channel": "HNZ",
            "sampling_rate": 200.0,
            "starttime": UTCDateTime(ns=ACCEL_T0),
        },
    )
    ObsStream([tr]).write(str(path), format="MSEED", encoding="FLOAT32", reclen=512)


def test_nan_and_inf_in_a_float32_minised_are_a_qa_error(tiny_campaign, tmp_path):
    _float32_chain(tiny_campaign / "accel" / "C1.mseed", 1000, 2500)
    store_dir = tmp_path / "s"
    r = run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir))
    assert r.returncode == 0, r.stderr
    assert "x XX.C1.01.HNZ: not_finite: accel/C1.mseed: sensor A1: 2 of 4000" in r.stdout
    first = str(np.datetime64(ACCEL_T0 + 1000 * 5_000_000, "ns"))
    assert f"the first at {first} UTC" in r.stdout
    store = Store(store_dir)
    a1 = store.read("accel", filters=pc.field("sensor_id") == "A1")
    bad = [r for r in a1.to_pylist() if r["status"] == "not_finite"]
    assert len(bad) == 2 and {r["raw"] for r in bad} == {0}
    assert all(r["value"] != r["value"] for r in bad)
    qa = [r for r in store.read("qa").to_pylist() if r["check"] == "not_finite"]
    assert len(qa) == 1 and qa[0]["severity"] == "error"
    before = {t: store.version(t) for t in TABLES}
    oma = run_ballast("oma", "tiny", "--store", str(store_dir))
    assert oma.returncode == 2, oma.stderr
    assert "sensor 'A1'" in oma.stderr and "accel/C1.mseed" in oma.stderr
    assert first in oma.stderr and "Traceback" not in oma.stderr
    assert {t: store.version(t) for t in TABLES} == before


def test_a_cbox_capture_written_twice_counts_every_repeated_frame(tiny_campaign, tmp_path):
    cap = tiny_campaign / "laser" / "p1.cbox.bin"
    cap.write_bytes(cap.read_bytes() * 2)
    store_dir = tmp_path / "s"
    r = run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir))
    assert r.returncode == 0, r.stderr
    assert (
        "x laser/p1.cbox.bin: repeated_frames: 3000 of 6000 frames repeat a counter already "
        "read (3000 identical to the first copy, 0 different" in r.stdout
    )
    laser = Store(store_dir).read("laser").to_pylist()
    p1 = [x for x in laser if x["source"] == "laser/p1.cbox.bin"]
    assert len(p1) == 6000  # two lasers x 3000 frames, each once
    assert len({(x["sensor_id"], x["t_ns"]) for x in p1}) == 6000


def _versions(store_dir) -> dict:
    return {t: Store(store_dir).version(t) for t in TABLES}


def _ingested(tiny_campaign, tmp_path):
    store_dir = tmp_path / "s"
    assert run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir)).returncode == 0
    return store_dir


def _refused(r, *named: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for text in named:
        assert text in r.stderr, (text, r.stderr)


def test_a_laser_file_rewritten_without_its_value_column_is_named(tiny_campaign, tmp_path):
    import pyarrow.parquet as pq

    store_dir = _ingested(tiny_campaign, tmp_path)
    part = next((store_dir / "raw" / "laser").rglob("*.parquet"))
    pq.write_table(pq.read_table(part).drop_columns(["value"]), part)
    before = _versions(store_dir)
    (tiny_campaign / "campaign.toml").write_text(
        (tiny_campaign / "campaign.toml")
        .read_text()
        .replace('structure = "test"', 'structure = "t2"')
    )
    r = run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir))
    _refused(r, "table laser is damaged", str(part), "no column(s) ['value']")
    assert "nothing new" not in r.stdout
    assert _versions(store_dir) == before


def test_a_deleted_parquet_file_is_a_damaged_store(tiny_campaign, tmp_path):
    store_dir = _ingested(tiny_campaign, tmp_path)
    part = next((store_dir / "raw" / "accel").rglob("*.parquet"))
    part.unlink()
    before = {t: v for t, v in _versions(store_dir).items()}
    r = run_ballast("oma", "tiny", "--store", str(store_dir))
    _refused(r, "table accel is damaged", part.name, "missing")
    assert "write" not in r.stderr.split("damaged")[0]
    assert _versions(store_dir) == before


def test_a_truncated_delta_log_json_names_the_file(tiny_campaign, tmp_path):
    store_dir = _ingested(tiny_campaign, tmp_path)
    log = sorted((store_dir / "results" / "runs" / "_delta_log").glob("*.json"))[-1]
    log.write_text(log.read_text()[:300])
    before = {t: Store(store_dir).version(t) for t in ("accel", "laser", "qa")}
    r = run_ballast("ingest", str(tiny_campaign), "--store", str(store_dir))
    _refused(r, "table runs is damaged", str(log), "not valid JSON")
    assert {t: Store(store_dir).version(t) for t in ("accel", "laser", "qa")} == before
