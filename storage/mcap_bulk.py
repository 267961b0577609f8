"""A bulk MCAP writer: many fixed-layout messages per call, chunks built with numpy.

The ``mcap`` package's writer costs about 5 us per message; an archive holds one message per
sample (millions).  This writer builds each chunk's message records and its message indexes
as arrays, and writes every other record (header, schemas, channels, chunks, attachments,
statistics, summary, footer) with the ``mcap`` package's own record classes, so the file is a
standard indexed MCAP (https://mcap.dev/spec) that ``mcap.reader`` and Foxglove read.  Every
CRC the format has is written: each chunk's ``uncompressed_crc``, the data section's CRC in
Data End and the summary CRC in the footer (a reader with CRC checks on detects a flipped bit).
"""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Opcode,
    RecordBuilder,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
#: message record header: opcode, length, channel id, sequence, log time, publish time
_MSG_HEAD = 1 + 8 + 2 + 4 + 8 + 8


class BulkWriter:
    """Write an indexed, zstd-chunked MCAP file from arrays of messages.

    Parameters
    ----------
    stream : binary file
        Open for writing (seekable not required).
    chunk_messages : int
        Messages per chunk.
    """

    def __init__(
        self, stream: BinaryIO, *, chunk_messages: int = 65536, library: str = "ballast"
    ) -> None:
        self._f = stream
        self._pos = 0
        self._chunk_messages = chunk_messages
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._counts: dict[int, int] = {}
        self._n = 0
        self._t_min: int | None = None
        self._t_max = 0
        self._zstd = zstandard.ZstdCompressor(level=3)
        self._crc = 0  # of the data section, then (from the summary's start) of the summary
        self._write(MAGIC)
        self._record(Header(profile="", library=library))

    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._pos += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _record(self, record) -> int:
        b = RecordBuilder()
        record.write(b)
        data = b.end()
        start = self._pos
        self._write(data)
        return start

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema id (from 1)."""
        s = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(s)
        self._record(s)
        return s.id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: dict[str, str] | None = None,
    ) -> int:
        """A channel id (from 1)."""
        c = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            metadata=metadata or {},
            schema_id=schema_id,
        )
        self._channels.append(c)
        self._record(c)
        return c.id

    def add_messages(
        self,
        channel: np.ndarray,
        log_time: np.ndarray,
        payload: np.ndarray,
        tails: list[bytes],
        tail_of: np.ndarray,
    ) -> None:
        """Add messages in the given order.

        Parameters
        ----------
        channel, log_time : numpy.ndarray
            Channel id (uint16) and log time (ns) of each message; publish time = log time,
            sequence = the message's index in the file.
        payload : numpy.ndarray
            ``(n, k)`` uint8: the fixed-size first part of each message's data.
        tails : list of bytes
            The distinct variable parts; message i's data ends with ``tails[tail_of[i]]``.
        tail_of : numpy.ndarray
            Index into ``tails`` per message.
        """
        for lo in range(0, len(channel), self._chunk_messages):
            hi = min(lo + self._chunk_messages, len(channel))
            self._chunk(channel[lo:hi], log_time[lo:hi], payload[lo:hi], tails, tail_of[lo:hi])

    def _chunk(self, channel, log_time, payload, tails, tail_of) -> None:
        n, k = payload.shape
        tail_len = np.array([len(t) for t in tails], dtype=np.int64)[tail_of]
        size = _MSG_HEAD + k + tail_len
        offsets = np.concatenate([[0], np.cumsum(size)[:-1]])
        buf = np.zeros(int(size.sum()), dtype=np.uint8)

        def put(at: np.ndarray, values: np.ndarray, dtype: str) -> None:
            raw = np.ascontiguousarray(values.astype(dtype)).view(np.uint8).reshape(len(at), -1)
            idx = at[:, None] + np.arange(raw.shape[1])[None, :]
            buf[idx] = raw

        put(offsets, np.full(n, Opcode.MESSAGE), "<u1")
        put(offsets + 1, size - 9, "<u8")
        put(offsets + 9, channel, "<u2")
        put(offsets + 11, np.arange(self._n, self._n + n), "<u4")
        put(offsets + 15, log_time, "<u8")
        put(offsets + 23, log_time, "<u8")
        buf[(offsets + 31)[:, None] + np.arange(k)[None, :]] = payload
        for j, tail in enumerate(tails):
            rows = np.flatnonzero(tail_of == j)
            if len(rows) and tail:
                at = offsets[rows] + 31 + k
                buf[at[:, None] + np.arange(len(tail))[None, :]] = np.frombuffer(tail, np.uint8)
        data = buf.tobytes()
        compressed = self._zstd.compress(data)
        t0, t1 = int(log_time.min()), int(log_time.max())
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=t0,
            message_end_time=t1,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        chunk_start = self._record(chunk)
        chunk_length = self._pos - chunk_start
        index_offsets = {}
        index_start = self._pos
        for cid in np.unique(channel):
            rows = np.flatnonzero(channel == cid)
            order = rows[np.argsort(log_time[rows], kind="stable")]
            pairs = np.empty((len(order), 2), dtype="<u8")
            pairs[:, 0] = log_time[order]
            pairs[:, 1] = offsets[order]
            body = (
                np.array([cid], "<u2").tobytes()
                + np.array([pairs.nbytes], "<u4").tobytes()
                + pairs.tobytes()
            )
            index_offsets[int(cid)] = self._pos
            self._write(
                bytes([Opcode.MESSAGE_INDEX]) + np.array([len(body)], "<u8").tobytes() + body
            )
            self._counts[int(cid)] = self._counts.get(int(cid), 0) + len(rows)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=t0,
                message_end_time=t1,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=index_offsets,
                message_index_length=self._pos - index_start,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._n += n
        self._t_min = t0 if self._t_min is None else min(self._t_min, t0)
        self._t_max = max(self._t_max, t1)

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        """An attachment (indexed in the summary)."""
        start = self._record(
            Attachment(
                create_time=create_time,
                log_time=log_time,
                name=name,
                media_type=media_type,
                data=data,
            )
        )
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=start,
                length=self._pos - start,
                log_time=log_time,
                create_time=create_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )

    def finish(self) -> None:
        """Data end, summary (schemas, channels, statistics, chunk and attachment indexes),
        summary offsets, footer, magic."""
        self._record(DataEnd(data_section_crc=self._crc))
        summary_start = self._pos
        self._crc = 0
        offsets = []
        groups = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (
                Opcode.STATISTICS,
                [
                    Statistics(
                        message_count=self._n,
                        schema_count=len(self._schemas),
                        channel_count=len(self._channels),
                        attachment_count=len(self._attachment_indexes),
                        metadata_count=0,
                        chunk_count=len(self._chunk_indexes),
                        message_start_time=self._t_min or 0,
                        message_end_time=self._t_max,
                        channel_message_counts=dict(self._counts),
                    )
                ],
            ),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
        ]
        for opcode, records in groups:
            if not records:
                continue
            start = self._pos
            for r in records:
                self._record(r)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode, group_start=start, group_length=self._pos - start
                )
            )
        summary_offset_start = self._pos
        for o in offsets:
            self._record(o)
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        self._record(
            Footer(
                summary_start=summary_start,
                summary_offset_start=summary_offset_start,
                summary_crc=zlib.crc32(footer_head, self._crc),
            )
        )
        self._write(MAGIC)
