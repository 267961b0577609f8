"""The MCAP archive's integrity: every CRC written and checked by the official ``mcap`` reader,
a status field of any length, and any valid protobuf of ``ballast.Sample`` read back."""

import struct
import zlib

import numpy as np
import pytest
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer
from mcap.stream_reader import CRCValidationError, StreamReader

from pipeline.ingest.campaign import read_campaign
from storage.mcap_archive import (
    SCHEMA_NAME,
    decode_sample,
    encode_fixed,
    encode_status,
    read_archive,
    sample_class,
    write_archive,
)


def _messages(path, validate: bool) -> list[bytes]:
    with path.open("rb") as f:
        return [m.data for _, _, m in make_reader(f, validate_crcs=validate).iter_messages()]


@pytest.fixture
def archive(tiny_campaign, tmp_path):
    path, _ = write_archive(tmp_path / "store", read_campaign(tiny_campaign))
    return path


def test_every_crc_is_written_and_valid(archive):
    records = list(
        StreamReader(str(archive), validate_crcs=True, skip_magic=False, emit_chunks=True).records
    )
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)
    assert next(r for r in records if isinstance(r, DataEnd)).data_section_crc != 0
    _messages(archive, validate=True)  # raises on a bad chunk CRC
    data = archive.read_bytes()
    footer = next(r for r in records if isinstance(r, Footer))
    # the summary CRC (https://mcap.dev/spec#footer-op0x02): summary start .. footer's fields
    end = len(data) - 8 - 4  # the magic, then the CRC itself
    assert footer.summary_crc == zlib.crc32(data[footer.summary_start : end])


def _flip_silently(path) -> int:
    """Flip one bit inside a chunk so that it still decompresses, to other bytes; returns the
    byte offset (the corruption a CRC exists to catch)."""
    data = bytearray(path.read_bytes())
    with path.open("rb") as f:
        index = make_reader(f).get_summary().chunk_indexes[0]
    # a chunk record: opcode, length, 3 x u64, u32 crc, u32-prefixed compression, u64 size
    body = index.chunk_start_offset + 9 + 8 * 3 + 4 + 4 + len("zstd") + 8
    original = zstandard.ZstdDecompressor().decompress(
        bytes(data[body : body + index.compressed_size])
    )
    for at in range(body + index.compressed_size // 2, body + index.compressed_size):
        data[at] ^= 0x10
        try:
            out = zstandard.ZstdDecompressor().decompress(
                bytes(data[body : body + index.compressed_size]),
                max_output_size=len(original),
            )
        except zstandard.ZstdError:
            out = None
        if out is not None and len(out) == len(original) and out != original:
            path.write_bytes(bytes(data))
            return at
        data[at] ^= 0x10
    raise AssertionError("no silent bit flip found")


def test_a_flipped_bit_in_a_chunk_is_detected(archive):
    good = _messages(archive, validate=True)
    _flip_silently(archive)
    assert _messages(archive, validate=False) != good  # without CRCs: silently other data
    with pytest.raises(CRCValidationError):
        _messages(archive, validate=True)


def test_a_flipped_bit_in_the_summary_breaks_its_crc(archive):
    data = bytearray(archive.read_bytes())
    with archive.open("rb") as f:
        records = list(StreamReader(f, skip_magic=False).records)
    footer = next(r for r in records if isinstance(r, Footer))
    data[footer.summary_start + 20] ^= 0x01
    end = len(data) - 8 - 4
    assert struct.unpack_from("<I", data, end)[0] != zlib.crc32(data[footer.summary_start : end])


@pytest.mark.parametrize("length", [0, 1, 2, 127, 128, 255, 256, 307, 16383, 16384, 70000])
def test_the_status_field_round_trips_at_any_length(length):
    status = "s" * length
    tails, index = encode_status(np.array(["ok", status], dtype=object))
    head = encode_fixed(np.array([5]), np.array([-7]), np.array([0.25]))[0].tobytes()
    for k, want in enumerate(["ok", status]):
        data = head + tails[index[k]]
        assert decode_sample(data) == (5, -7, 0.25, want)
        assert sample_class().FromString(data).status == want  # the protobuf library agrees


def test_a_long_status_reaches_the_archive_and_back(tiny_campaign, tmp_path):
    c = read_campaign(tiny_campaign)
    long = "x" * 300
    s = next(s for s in c.streams if s.kind == "laser")
    s.status[:3] = long
    path, _ = write_archive(tmp_path / "store", c)
    back = read_archive(path)[f"/laser/{s.sensor_id}/{s.source.rsplit('/', 1)[-1]}"]
    assert list(back["status"][:4]) == [long, long, long, s.status[3]]
    _messages(path, validate=True)


def test_read_archive_reads_the_mcap_protobuf_writer(tmp_path):
    from mcap_protobuf.writer import Writer

    Sample = sample_class()
    samples = [(1_000 + k, k - 3, k * 0.5, "ok" if k % 3 else "no_target" * k) for k in range(50)]
    path = tmp_path / "other.mcap"
    with path.open("wb") as f, Writer(f) as w:
        for t, raw, value, status in samples:
            w.write_message(
                "/laser/L1/x.csv",
                Sample(t_ns=t, raw=raw, value=value, status=status),
                log_time=t,
                publish_time=t,
            )
    d = read_archive(path)["/laser/L1/x.csv"]
    assert d["t_ns"].tolist() == [s[0] for s in samples]
    assert d["raw"].tolist() == [s[1] for s in samples]
    assert d["value"].tolist() == [s[2] for s in samples]
    assert d["status"].tolist() == [s[3] for s in samples]
    with path.open("rb") as f:
        schema = next(iter(make_reader(f).get_summary().schemas.values()))
    assert schema.name == SCHEMA_NAME


def test_read_archive_takes_fields_in_any_order():
    Sample = sample_class()
    parts = [
        Sample(status="late").SerializeToString(),
        Sample(value=-1.5).SerializeToString(),
        Sample(raw=42).SerializeToString(),
        Sample(t_ns=9).SerializeToString(),
    ]
    assert decode_sample(b"".join(parts)) == (9, 42, -1.5, "late")
