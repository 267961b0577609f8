"""The raw layer in the store: idempotent, versioned, atomic, lossless (Delta, Parquet, MCAP)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pytest

from pipeline.ingest.campaign import read_campaign
from storage.delta import Store
from storage.mcap_archive import read_archive, write_archive
from storage.raw import read_stream, write_campaign
from tests.conftest import SHARED_DATA

TABLES = ("accel", "laser", "qa", "runs")


def versions(store):
    return {t: store.version(t) for t in TABLES}


def test_ingest_is_idempotent_and_lossless(tiny_campaign, tmp_path):
    store = Store(tmp_path / "store")
    c = read_campaign(tiny_campaign)
    first = write_campaign(store, c)
    assert first.written["accel"] == 8000 and first.written["laser"] == 2 * (3000 + 2500)
    before = versions(store)
    again = write_campaign(store, read_campaign(tiny_campaign))
    assert not any(again.written.values())
    assert versions(store) == before
    for s in c.streams:
        back = read_stream(store, s.kind, "tiny", s.sensor_id)
        mine = [x for x in c.streams if x.sensor_id == s.sensor_id]
        t = np.concatenate([x.t_ns for x in mine])
        order = np.argsort(t, kind="stable")
        np.testing.assert_array_equal(back["t_ns"], t[order])
        np.testing.assert_array_equal(back["raw"], np.concatenate([x.raw for x in mine])[order])
        np.testing.assert_array_equal(back["value"], np.concatenate([x.value for x in mine])[order])


def test_a_changed_file_is_a_new_version_and_the_old_stays_readable(tiny_campaign, tmp_path):
    store = Store(tmp_path / "store")
    write_campaign(store, read_campaign(tiny_campaign))
    v0 = store.version("laser")
    old = store.read("laser").sort_by([("stream_id", "ascending"), ("t_ns", "ascending")])
    csv = tiny_campaign / "laser" / "p2.csv"
    lines = csv.read_text().splitlines()
    lines[100] = lines[100].rsplit(";", 1)[0] + ";no target"
    csv.write_text("\n".join(lines) + "\n")
    out = write_campaign(store, read_campaign(tiny_campaign))
    assert out.written["laser"] == 11000
    assert out.previous_files is not None
    assert store.version("laser") == v0 + 2  # staged beside the old, then the old pruned
    again = store.read("laser", version=v0).sort_by(
        [("stream_id", "ascending"), ("t_ns", "ascending")]
    )
    assert again.equals(old)
    now = store.read("laser")
    assert now.num_rows == old.num_rows  # replaced, not appended
    assert pc.sum(pc.equal(now["status"], "no_target")).as_py() == 1


def test_mcap_archive_round_trip(tiny_campaign, tmp_path):
    c = read_campaign(tiny_campaign)
    path, wrote = write_archive(tmp_path / "store", c)
    assert wrote and path.stat().st_size > 0
    assert write_archive(tmp_path / "store", c) == (path, False)
    topics = read_archive(path)
    for s in c.streams:
        topic = (
            f"/accel/{s.sensor_id}"
            if s.kind == "accel"
            else f"/laser/{s.sensor_id}/{Path(s.source).name}"
        )
        d = topics[topic]
        np.testing.assert_array_equal(d["t_ns"], s.t_ns)
        np.testing.assert_array_equal(d["log_time"], s.t_ns)
        np.testing.assert_array_equal(d["raw"], s.raw)
        np.testing.assert_array_equal(d["value"], s.value)
        assert list(d["status"]) == list(s.status)
    assert not list(path.parent.glob(".*.tmp"))


def test_mcap_messages_decode_with_the_protobuf_library(tiny_campaign, tmp_path):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader

    from storage.mcap_archive import SCHEMA_NAME

    c = read_campaign(tiny_campaign)
    path, _ = write_archive(tmp_path / "store", c)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(len(s) for s in c.streams)
        schema = next(iter(summary.schemas.values()))
        pool = descriptor_pool.DescriptorPool()
        pool.Add(descriptor_pb2.FileDescriptorSet.FromString(schema.data).file[0])
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(SCHEMA_NAME))
        attachments = {a.name for a in reader.iter_attachments()}
        assert attachments == {"campaign.toml", "laser/p1.cbox.json"}
        units = set()
        for i, (_, channel, message) in enumerate(reader.iter_messages()):
            m = cls.FromString(message.data)
            assert m.t_ns == message.log_time and m.status
            units.add(channel.metadata["unit"])
            if i > 5000:
                break
        assert units <= {"m", "m/s^2"}


def test_analysts_read_the_tables_with_duckdb(tiny_campaign, tmp_path):
    duckdb = pytest.importorskip("duckdb")
    store = Store(tmp_path / "store")
    write_campaign(store, read_campaign(tiny_campaign))
    laser = store.dataset("laser")  # noqa: F841 (read by duckdb by name)
    n = duckdb.sql("select sensor_id, count(*) n from laser group by 1 order by 1").fetchall()
    assert n == [("L1", 5500), ("L2", 5500)]


def _campaign_rows(table, campaign):
    return table.filter(pc.equal(table["campaign"], campaign)).num_rows


@pytest.mark.skipif(not (SHARED_DATA / "sample-campaign").is_dir(), reason=f"no {SHARED_DATA}")
def test_killed_ingest_leaves_the_store_as_before(tiny_campaign, tmp_path):
    store_dir = tmp_path / "store"
    store = Store(store_dir)
    write_campaign(store, read_campaign(tiny_campaign))
    before = {t: store.read(t) for t in TABLES}
    cmd = [
        sys.executable,
        "-m",
        "ballast",
        "ingest",
        str(SHARED_DATA / "sample-campaign"),
        "--store",
        str(store_dir),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    archive_dir = store_dir / "mcap" / "sample-campaign"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and not list(archive_dir.glob(".*.tmp")):
        time.sleep(0.02)
    assert proc.poll() is None, "ingest finished before it could be killed"
    time.sleep(0.3)  # halfway through writing the archive
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not list(archive_dir.glob("*.mcap"))  # no archive appears half-written
    for t in TABLES:  # every table readable; the tiny campaign's rows untouched
        assert _campaign_rows(store.read(t), "tiny") == _campaign_rows(before[t], "tiny")
    done = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert _campaign_rows(store.read("accel"), "sample-campaign") == 14 * 120000  # no duplicates
    assert _campaign_rows(store.read("laser"), "sample-campaign") == 2 * (13130 + 14170)
    assert [p.name.endswith(".mcap") for p in archive_dir.iterdir()] == [True]  # temp file gone
