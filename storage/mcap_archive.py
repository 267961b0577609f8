"""The lossless MCAP archive of a campaign: one protobuf message per sample, zstd chunks.

One channel per stream (topic ``/accel/<sensor>`` or ``/laser/<sensor>/<file>``) with the unit
and calibration in its metadata; log time is the sample's UTC ns; the manifest and the
sidecars are attachments.  Foxglove plots the fields of ``ballast.Sample`` directly.  The file
is named by the campaign's input hash and written atomically (temporary name, then rename), so
a changed campaign adds a new archive and never overwrites one.
"""

from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path

import numpy as np
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader

from pipeline.ingest.campaign import Campaign
from storage.files import write_via_temporary
from storage.mcap_bulk import BulkWriter

SCHEMA_NAME = "ballast.Sample"


def sample_schema() -> bytes:
    """The FileDescriptorSet of ``ballast.Sample``: t_ns, raw (sfixed64), value (double),
    status (string, "ok" or a code)."""
    fdp = descriptor_pb2.FileDescriptorProto(
        name="ballast_sample.proto", package="ballast", syntax="proto3"
    )
    msg = fdp.message_type.add(name="Sample")
    F = descriptor_pb2.FieldDescriptorProto
    for number, (name, kind) in enumerate(
        [
            ("t_ns", F.TYPE_SFIXED64),
            ("raw", F.TYPE_SFIXED64),
            ("value", F.TYPE_DOUBLE),
            ("status", F.TYPE_STRING),
        ],
        start=1,
    ):
        msg.field.add(name=name, number=number, type=kind, label=F.LABEL_OPTIONAL)
    return descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()


_FIXED = np.dtype(
    [("k1", "u1"), ("t", "<i8"), ("k2", "u1"), ("raw", "<i8"), ("k3", "u1"), ("value", "<f8")]
)


def encode_fixed(t_ns: np.ndarray, raw: np.ndarray, value: np.ndarray) -> np.ndarray:
    """``(n, 27)`` uint8: the wire encoding of fields 1-3 (sfixed64, sfixed64, double)."""
    rec = np.empty(len(t_ns), _FIXED)
    rec["k1"], rec["k2"], rec["k3"] = 0x09, 0x11, 0x19
    rec["t"], rec["raw"], rec["value"] = t_ns, raw, value
    return rec.view(np.uint8).reshape(len(rec), _FIXED.itemsize)


def varint(n: int) -> bytes:
    """The protobuf base-128 varint of a non-negative integer."""
    out = bytearray()
    while True:
        low, n = n & 0x7F, n >> 7
        out.append(low | (0x80 if n else 0))
        if not n:
            return bytes(out)


def encode_status(status: np.ndarray) -> tuple[list[bytes], np.ndarray]:
    """The distinct encodings of field 4 (tag, varint length, UTF-8) and, per sample, which
    one it ends with."""
    names, index = np.unique(np.asarray(status).astype(str), return_inverse=True)
    tails = []
    for name in names:
        data = name.encode()
        tails.append(b"\x22" + varint(len(data)) + data)
    return tails, index


@functools.cache
def sample_class() -> type:
    """The protobuf message class of ``ballast.Sample`` (from :func:`sample_schema`)."""
    from google.protobuf import descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for fdp in descriptor_pb2.FileDescriptorSet.FromString(sample_schema()).file:
        pool.Add(fdp)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(SCHEMA_NAME))


def decode_sample(data: bytes) -> tuple[int, int, float, str]:
    """``(t_ns, raw, value, status)`` of one ``ballast.Sample`` message, any valid protobuf
    encoding of it (fields in any order, repeated, unknown fields skipped)."""
    m = sample_class().FromString(data)
    return m.t_ns, m.raw, m.value, m.status


def archive_path(root: Path, campaign: Campaign) -> Path:
    """Where a campaign's archive lives in the store."""
    return root / "mcap" / campaign.id / f"{campaign.input_hash[:16]}.mcap"


def _add_samples(w: BulkWriter, streams, channels: list[int]) -> None:
    """Every sample of every stream, in time order, one message each."""
    t_all = np.concatenate([s.t_ns for s in streams])
    order = np.argsort(t_all, kind="stable")
    which = np.concatenate(
        [np.full(len(s), c, np.uint16) for s, c in zip(streams, channels, strict=True)]
    )
    payload = encode_fixed(
        t_all,
        np.concatenate([s.raw for s in streams]),
        np.concatenate([s.value for s in streams]),
    )
    tails, tail_of = encode_status(np.concatenate([s.status for s in streams]))
    w.add_messages(which[order], t_all[order], payload[order], tails, tail_of[order])


def write_archive(root: Path, campaign: Campaign) -> tuple[Path, bool]:
    """Write the campaign's MCAP archive unless it exists; returns (path, written).

    Written through :func:`storage.files.write_via_temporary` (a killed writer's temporary is
    removed by the next write)."""
    path = archive_path(root, campaign)
    if path.exists():
        return path, False
    path.parent.mkdir(parents=True, exist_ok=True)
    now = time.time_ns()
    write_via_temporary(path, lambda tmp: _write_mcap(tmp, campaign, now))
    return path, True


def _write_mcap(tmp: Path, campaign: Campaign, now: int) -> None:
    """The archive's whole content into ``tmp``, synced to disk."""
    with tmp.open("wb") as f:
        w = BulkWriter(f)
        schema_id = w.register_schema(SCHEMA_NAME, "protobuf", sample_schema())
        channels = []
        for s in campaign.streams:
            if s.kind == "accel":
                topic = f"/accel/{s.sensor_id}"
            else:
                topic = f"/laser/{s.sensor_id}/{Path(s.source).name}"
            meta = {
                "unit": s.unit,
                "stream_id": s.stream_id,
                "sensor_id": s.sensor_id,
                "source": s.source,
                "fs_hz": repr(s.fs_hz),
                **{
                    k: json.dumps(v, default=str)
                    for k, v in s.meta.items()
                    if not isinstance(v, np.ndarray)
                },
            }
            channels.append(w.register_channel(topic, "protobuf", schema_id, meta))
        streams = campaign.streams or []
        if streams:
            _add_samples(w, streams, channels)
        manifest = (campaign.folder / "campaign.toml").read_bytes()
        w.add_attachment(now, now, "campaign.toml", "application/toml", manifest)
        for p in campaign.manifest.passages:
            for rel in p.laser_files:
                side = (campaign.folder / rel).with_name(
                    Path(rel).name.removesuffix(".bin") + ".json"
                )
                if rel.endswith(".cbox.bin") and side.is_file():
                    w.add_attachment(
                        now,
                        now,
                        side.relative_to(campaign.folder).as_posix(),
                        "application/json",
                        side.read_bytes(),
                    )
        w.finish()
        f.flush()
        os.fsync(f.fileno())


def read_archive(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Every channel of an archive back as arrays, keyed by topic."""
    out: dict[str, dict[str, list]] = {}
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            d = out.setdefault(
                channel.topic, {"t_ns": [], "raw": [], "value": [], "status": [], "log_time": []}
            )
            t, raw, value, status = decode_sample(message.data)
            d["t_ns"].append(t)
            d["raw"].append(raw)
            d["value"].append(value)
            d["status"].append(status)
            d["log_time"].append(message.log_time)
    return {k: {c: np.asarray(v) for c, v in d.items()} for k, d in out.items()}
