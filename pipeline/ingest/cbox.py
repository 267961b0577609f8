"""Micro-Epsilon C-Box/2A raw Ethernet capture (``*.cbox.bin``) and its sidecar (``*.cbox.json``).

The TCP byte stream as received (docs/formats.md section 3a): little-endian packets of a 28-byte
header (preamble ``SAEM``, order and serial numbers, two flag words, bytes per frame, frames in
the packet, counter of the first frame) and the frames, uint32 values each.  The stream may
start mid-packet and end truncated: the parser resynchronises on the preamble and reports every
skipped byte range, counter gap, counter wrap and truncated packet.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from pipeline.ingest.optoncdt import decode
from pipeline.ingest.records import (
    Finding,
    IngestError,
    ReadResult,
    Stream,
    first_hole,
    first_offset,
    read_file_bytes,
    sample_times_ns,
)

PREAMBLE = b"SAEM"
HEADER = struct.Struct("<4sIIIIHHI")
MAX_VALUES_PER_FRAME = 64
#: the longest packet: its header and 65535 frames (a uint16 count) of 64 values
MAX_PACKET = HEADER.size + 0xFFFF * 4 * MAX_VALUES_PER_FRAME


@dataclass
class Packet:
    """One packet's header."""

    offset: int
    order: int
    serial: int
    flags1: int
    flags2: int
    bytes_per_frame: int
    n_frames: int
    counter: int


@dataclass
class Capture:
    """What :func:`parse_cbox` found in a byte stream.

    Attributes
    ----------
    frames : numpy.ndarray
        ``(n_frames, values_per_frame)`` uint32 values.
    counters : numpy.ndarray
        int64 frame counters, unwrapped (monotone across uint32 wraps), relative to the first
        packet's counter plus that counter.
    skipped : list of (offset, length)
        Byte ranges that were not part of a packet (garbage, a partial first packet).
    truncated : tuple of (offset, missing bytes) or None
        A last packet cut short; its whole frames are kept.
    gaps : list of (counter, missing frames)
        Counter jumps between packets.
    wraps : int
        Times the uint32 counter wrapped.
    backwards : list of (counter, frames)
        Packets whose counter went back (repeated or reordered frames).
    """

    frames: np.ndarray
    counters: np.ndarray
    packets: list[Packet] = field(default_factory=list)
    skipped: list[tuple[int, int]] = field(default_factory=list)
    truncated: tuple[int, int] | None = None
    gaps: list[tuple[int, int]] = field(default_factory=list)
    wraps: int = 0
    backwards: list[tuple[int, int]] = field(default_factory=list)


def _plausible(p: Packet, values_per_frame: int | None, remaining: int) -> bool:
    if p.bytes_per_frame == 0 or p.bytes_per_frame % 4 or p.n_frames == 0:
        return False
    if p.bytes_per_frame > 4 * MAX_VALUES_PER_FRAME:
        return False
    return values_per_frame is None or p.bytes_per_frame == 4 * values_per_frame


def parse_cbox(
    data: bytes, values_per_frame: int | None = None, *, source: str = "<bytes>"
) -> Capture:
    """Parse a C-Box/2A byte stream.

    Parameters
    ----------
    data : bytes
        The capture.
    values_per_frame : int, optional
        Expected values per frame (from the sidecar); a packet that disagrees is not a packet.
    source : str
        File name for messages.

    Raises
    ------
    IngestError
        When no packet is found, or the packets disagree on the frame size.
    """
    n = len(data)
    pos = 0
    packets: list[Packet] = []
    chunks: list[np.ndarray] = []
    skipped: list[tuple[int, int]] = []
    truncated = None
    while pos < n:
        start = data.find(PREAMBLE, pos)
        if start < 0:
            skipped.append((pos, n - pos))
            break
        if start + HEADER.size > n:
            if start > pos:
                skipped.append((pos, start - pos))
            truncated = (start, start + HEADER.size - n)
            break
        fields = HEADER.unpack_from(data, start)
        p = Packet(start, *fields[1:])
        if not _plausible(p, values_per_frame, n - start):
            # a preamble inside data: not a packet; look further
            nxt = data.find(PREAMBLE, start + 1)
            end = n if nxt < 0 else nxt
            skipped.append((pos, end - pos))
            pos = end
            continue
        if start > pos:
            skipped.append((pos, start - pos))
        body = start + HEADER.size
        size = p.bytes_per_frame * p.n_frames
        whole = min(p.n_frames, (n - body) // p.bytes_per_frame)
        if whole < p.n_frames:
            truncated = (start, body + size - n)
            p.n_frames = whole
        if whole:
            values = np.frombuffer(data, "<u4", whole * p.bytes_per_frame // 4, body)
            chunks.append(values.reshape(whole, p.bytes_per_frame // 4))
            packets.append(p)
        if truncated is not None:
            break
        pos = body + size
    if not packets:
        raise IngestError(f"{source}: no C-Box packet found in {n} bytes (preamble 'SAEM')")
    sizes = {p.bytes_per_frame for p in packets}
    if len(sizes) > 1:
        raise IngestError(f"{source}: packets disagree on bytes per frame: {sorted(sizes)}")
    counters, gaps, wraps, backwards = _unwrap(packets)
    return Capture(
        np.concatenate(chunks), counters, packets, skipped, truncated, gaps, wraps, backwards
    )


def _unwrap(packets: list[Packet]) -> tuple[np.ndarray, list, int, list]:
    out = []
    gaps, backwards = [], []
    wraps = 0
    base = packets[0].counter
    prev_end = None
    prev_raw = None
    for p in packets:
        if prev_end is None:
            first = base
        else:
            diff = (p.counter - (prev_end % 2**32)) % 2**32
            if diff >= 2**31:
                diff -= 2**32
            first = prev_end + diff
            if diff > 0:
                gaps.append((p.counter, diff))
            elif diff < 0:
                backwards.append((p.counter, p.n_frames))
            if p.counter < prev_raw:
                wraps += diff >= 0
        out.append(first + np.arange(p.n_frames, dtype=np.int64))
        prev_end = first + p.n_frames
        prev_raw = p.counter
    return np.concatenate(out), gaps, wraps, backwards


@dataclass(frozen=True)
class Sidecar:
    """The ``*.cbox.json`` sidecar."""

    values: tuple[str, ...]
    fs_hz: float
    t0_ns: int
    counter0: int
    range_mm: dict[str, float]


def parse_utc_ns(text: str, where: str) -> int:
    """ISO 8601 time with a zone to UTC ns (sub-microsecond digits kept)."""
    if not isinstance(text, str):
        raise IngestError(f"{where}: expected an ISO 8601 time string, got {text!r}")
    s = text.strip().replace("Z", "+00:00")
    frac_ns = 0
    sep = "." if "." in s else "," if "," in s else None
    if sep:
        head, rest = s.split(sep, 1)
        n_digits = len(rest) - len(rest.lstrip("0123456789"))
        digits, zone = rest[:n_digits], rest[n_digits:]
        frac_ns = int((digits + "000000000")[:9])
        s = head + zone
    try:
        dt = datetime.fromisoformat(s)
    except ValueError:
        raise IngestError(f"{where}: not an ISO 8601 time: {text!r}") from None
    if dt.tzinfo is None:
        raise IngestError(f"{where}: time {text!r} has no zone (write Z for UTC)")
    return int(dt.timestamp()) * 1_000_000_000 + frac_ns


def read_sidecar(path: Path) -> Sidecar:
    """Read and check a sidecar; errors name the file and key."""
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise IngestError(f"{path}: cannot read sidecar: {exc.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise IngestError(f"{path}: sidecar is not valid JSON: {exc}") from None
    if not isinstance(d, dict):
        raise IngestError(f"{path}: sidecar must be a JSON object")
    for key in ("values", "fs_hz", "t0_utc", "counter0"):
        if key not in d:
            raise IngestError(f"{path}: sidecar key {key!r} is missing")
    values = d["values"]
    if not (isinstance(values, list) and values and all(isinstance(v, str) for v in values)):
        raise IngestError(
            f"{path}: values: expected a list of names like ['S1', 'S2'], got {values!r}"
        )
    fs = d["fs_hz"]
    if isinstance(fs, bool) or not isinstance(fs, int | float) or not fs > 0:
        raise IngestError(f"{path}: fs_hz: expected a rate > 0 Hz, got {fs!r}")
    c0 = d["counter0"]
    if isinstance(c0, bool) or not isinstance(c0, int) or not 0 <= c0 < 2**32:
        raise IngestError(f"{path}: counter0: expected a uint32 counter, got {c0!r}")
    ranges = {}
    sensors = d.get("sensors") or {}
    if not isinstance(sensors, dict):
        raise IngestError(
            f"{path}: sensors: expected an object like {{'S1': {{'range_mm': 50}}}}, "
            f"got {type(sensors).__name__}"
        )
    for name, info in sensors.items():
        r = info.get("range_mm") if isinstance(info, dict) else None
        if r is not None:
            if isinstance(r, bool) or not isinstance(r, int | float):
                raise IngestError(
                    f"{path}: sensors.{name}.range_mm: expected a number of mm, got {r!r}"
                )
            ranges[name] = float(r)
    return Sidecar(
        tuple(values), float(fs), parse_utc_ns(d["t0_utc"], f"{path}: t0_utc"), c0, ranges
    )


def capture_findings(cap: Capture, stream: str, fs_hz: float) -> list[Finding]:
    """QA findings of a parse: skipped bytes, truncation, gaps, wraps, counters going back."""
    out = []
    for offset, length in cap.skipped:
        out.append(
            Finding(
                stream,
                "skipped_bytes",
                float(length),
                "bytes",
                "warning",
                f"skipped {length} bytes at byte offset {offset} (resynchronised on the preamble)",
            )
        )
    if cap.truncated is not None:
        offset, missing = cap.truncated
        out.append(
            Finding(
                stream,
                "truncated_packet",
                float(missing),
                "bytes",
                "warning",
                f"the packet at byte offset {offset} is cut short by {missing} bytes; "
                "its whole frames are kept",
            )
        )
    for counter, missing in cap.gaps:
        out.append(
            Finding(
                stream,
                "counter_gap",
                float(missing),
                "frames",
                "warning",
                f"{missing} frames missing before counter {counter} "
                f"({missing / fs_hz * 1e3:.1f} ms, kept as a gap)",
            )
        )
    if cap.wraps:
        out.append(
            Finding(
                stream,
                "counter_wrap",
                float(cap.wraps),
                "wraps",
                "info",
                f"the uint32 frame counter wrapped {cap.wraps} time(s); unwrapped",
            )
        )
    for counter, frames in cap.backwards:
        out.append(
            Finding(
                stream,
                "counter_backwards",
                float(frames),
                "frames",
                "error",
                f"the counter went back to {counter} (a packet of {frames} frames); frames "
                "whose counter was already read are counted in repeated_frames",
            )
        )
    return out


def repeated_frames(cap: Capture) -> tuple[np.ndarray, int, int]:
    """Frames whose counter was already read (a capture written twice into one file, a
    re-sent packet).

    Returns
    -------
    keep : numpy.ndarray
        bool per frame: the first frame read of each counter.
    repeated : int
        Frames dropped (their counter came before).
    identical : int
        Of those, how many hold the same values as the frame kept.
    """
    uniq, first = np.unique(cap.counters, return_index=True)
    keep = np.zeros(len(cap.counters), bool)
    keep[first] = True
    dup = np.flatnonzero(~keep)
    src = first[np.searchsorted(uniq, cap.counters[dup])]
    identical = int(np.count_nonzero(np.all(cap.frames[dup] == cap.frames[src], axis=1)))
    return keep, len(dup), identical


def _repeat_finding(stream: str, repeated: int, identical: int, total: int) -> Finding:
    """The error finding of frames read twice (only the first copy is kept)."""
    return Finding(
        stream,
        "repeated_frames",
        float(repeated),
        "frames",
        "error",
        f"{repeated} of {total} frames repeat a counter already read ({identical} identical "
        f"to the first copy, {repeated - identical} different; the capture written twice "
        "into one file?); only the first frame of each counter is kept",
    )


def _refuse_without_packet(path: Path, rel: str) -> None:
    """Refuse a capture with no preamble anywhere, reading it in chunks (a 2 GiB file of
    zeros in 4 MiB of memory, where :func:`parse_cbox` would hold all of it).

    Raises
    ------
    IngestError
        No ``SAEM`` in the file (naming its size), or it cannot be read.
    """
    if first_offset(path, rel, PREAMBLE) < 0:
        size = path.stat().st_size
        if size:
            raise IngestError(f"{rel}: no C-Box packet found in {size} bytes (preamble 'SAEM')")


def _refuse_a_hole(path: Path, rel: str) -> None:
    """Refuse a capture with a sparse hole longer than any packet (a valid capture and then
    2 GiB of zeros that no disk holds, as a preallocated or cut file has), found from the
    file's extents before it is read: :func:`parse_cbox` would hold the zeros in memory and
    skip them with a warning.

    Raises
    ------
    IngestError
        Naming the byte offset where the hole starts and its length.
    """
    hole = first_hole(path, rel, MAX_PACKET + 1)
    if hole is None:
        return
    start, end = hole
    where = "the end of the file" if end == path.stat().st_size else f"byte offset {end}"
    raise IngestError(
        f"{rel}: byte offset {start}: a hole (zeros, no data on disk) of {end - start} bytes "
        f"to {where}, longer than any C-Box packet ({MAX_PACKET} bytes): not part of a "
        "capture (a preallocated file, or one cut short?); cut the file there "
        f"(truncate -s {start}) or export the capture again"
    )


def read_cbox(
    path: Path, lasers: dict[int, tuple[str, float]], *, rel: str | None = None
) -> ReadResult:
    """Read a capture and its sidecar into one stream per laser.

    Parameters
    ----------
    path : Path
        The ``*.cbox.bin`` file; its sidecar is ``*.cbox.json`` beside it.
    lasers : dict
        Manifest lasers by sensor input number: ``{channel: (sensor_id, range_mm)}``.
    rel : str, optional
        The path as the manifest names it (for stream ids and messages).

    Raises
    ------
    IngestError
        For a missing or inconsistent sidecar (values against frame size, a range that differs
        from the manifest's), an unreadable capture, or a laser whose input is not recorded.
    """
    rel = rel or path.name
    sidecar_path = path.with_name(path.name.removesuffix(".bin") + ".json")
    if not sidecar_path.is_file():
        raise IngestError(f"{rel}: no sidecar {sidecar_path.name} beside the capture")
    sc = read_sidecar(sidecar_path)
    _refuse_without_packet(path, rel)
    _refuse_a_hole(path, rel)
    data = read_file_bytes(path, rel)
    first = data.find(PREAMBLE)
    if first >= 0 and first + HEADER.size <= len(data):
        bpf = HEADER.unpack_from(data, first)[5]
        if bpf != 4 * len(sc.values):
            raise IngestError(
                f"{sidecar_path.name}: values lists {len(sc.values)} values per frame "
                f"({list(sc.values)}) but the packet at byte offset {first} of {rel} has "
                f"{bpf} bytes per frame ({bpf // 4} values)"
            )
    cap = parse_cbox(data, len(sc.values), source=rel)
    findings = capture_findings(cap, rel, sc.fs_hz)
    keep, repeated, identical = repeated_frames(cap)
    if repeated:
        findings.append(_repeat_finding(rel, repeated, identical, len(keep)))
    frames, counters = cap.frames[keep], cap.counters[keep]
    first = (int(cap.counters[0]) - sc.counter0 + 2**31) % 2**32 - 2**31  # signed, modulo 2^32
    rel_counter = first + (counters - cap.counters[0])
    t_ns = sample_times_ns(sc.t0_ns, sc.fs_hz, rel_counter)
    orphan = [
        v for v in sc.values if v.startswith("S") and v[1:].isdigit() and int(v[1:]) not in lasers
    ]
    if orphan:
        raise IngestError(
            f"{sidecar_path.name}: values {orphan} have no laser in campaign.toml "
            "(add [[lasers]] with that channel)"
        )
    streams = []
    for channel, (sensor_id, range_mm) in sorted(lasers.items()):
        name = f"S{channel}"
        if name not in sc.values:
            raise IngestError(
                f"{sidecar_path.name}: values {list(sc.values)} has no {name} for laser "
                f"{sensor_id!r} (channel = {channel})"
            )
        side_range = sc.range_mm.get(name)
        if side_range is not None and side_range != float(range_mm):
            raise IngestError(
                f"{sidecar_path.name}: sensors.{name}.range_mm is {side_range:g} mm but the "
                f"manifest's laser {sensor_id!r} says range_mm = {range_mm:g}"
            )
        raw = frames[:, sc.values.index(name)].astype(np.int64)
        d_m, status = decode(raw, float(range_mm))
        bad = int(np.count_nonzero(status != "ok"))
        if bad:
            kinds = {s: int(np.count_nonzero(status == s)) for s in set(status) - {"ok"}}
            findings.append(
                Finding(
                    f"{rel}#{name}",
                    "error_codes",
                    float(bad),
                    "samples",
                    "warning",
                    f"{bad} samples not ok: {kinds} (kept as NaN with status)",
                )
            )
        streams.append(
            Stream(
                f"{rel}#{name}",
                sensor_id,
                "laser",
                t_ns,
                raw,
                d_m,
                status,
                "m",
                sc.fs_hz,
                rel,
                {"range_mm": float(range_mm), "counter0": sc.counter0, "frames": len(raw)},
            )
        )
    return ReadResult(streams, findings)
