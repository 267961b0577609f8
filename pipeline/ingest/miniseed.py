"""miniSEED 2.4 accelerometer records, through obspy (docs/formats.md section 4a).

One stream per NSLC id, counts as recorded, m/s^2 through the manifest's sensitivity.  The
record headers are scanned first, from a read-only map of the file, for what obspy's traces do
not keep per record (the clock-locked flag and blockette 1001's timing quality) and so that a
file that stops being miniSEED at some byte is refused there before obspy decodes any of it.
Segments of one id are joined here, not by obspy's merge (which masks conflicts): a gap stays a
gap (no rows for missing samples), an overlap whose samples are identical is merged, a
conflicting one is an error.

:func:`read_miniseed` runs the steps: :func:`mapped_file`, :func:`record_headers`,
:func:`_obspy_read`, :func:`_file_findings`, :func:`_traces_by_id`, then one
:func:`_accel_stream` per id.
"""

from __future__ import annotations

import mmap
import os
import struct
import warnings
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.ingest.records import (
    Finding,
    IngestError,
    ReadResult,
    Stream,
    sample_times_ns,
)

#: Bytes of a record's fixed header.
FIXED_HEADER = 48


@dataclass(frozen=True)
class RecordHeader:
    """What a record's fixed header and blockettes say about timing.

    Attributes
    ----------
    offset : int
        Byte offset of the record in the file.
    nslc : str
        ``NET.STA.LOC.CHA``.
    start_ns : int
        UTC ns of the first sample (the header's time correction applied if it was not).
    n_samples : int
        Samples in the record.
    clock_locked : bool
        The I/O flag "clock locked".
    timing_quality : int or None
        Blockette 1001's timing quality (%), if present.
    length : int
        Record length (bytes, from blockette 1000).
    """

    offset: int
    nslc: str
    start_ns: int
    n_samples: int
    clock_locked: bool
    timing_quality: int | None
    length: int = 0


def _btime_ns(year: int, day: int, hour: int, minute: int, sec: int, tenth_ms: int) -> int:
    """UTC ns of a SEED BTIME (day of year from 1, ten-thousandths of a second)."""
    days = (np.datetime64(f"{year:04d}-01-01") - np.datetime64("1970-01-01")).astype(int) + day - 1
    return ((int(days) * 86400 + hour * 3600 + minute * 60 + sec) * 10_000 + tenth_ms) * 100_000


def _byte_order(head: bytes, pos: int, source: str) -> str:
    """``>`` or ``<``: the order in which the header's year reads 1900 to 2200.

    Raises
    ------
    IngestError
        Neither order gives such a year (naming the byte offset).
    """
    for order in (">", "<"):
        if 1900 <= struct.unpack_from(order + "H", head, 20)[0] <= 2200:
            return order
    raise IngestError(f"{source}: byte offset {pos}: not a miniSEED record header")


def _nslc(head: bytes) -> str:
    """``NET.STA.LOC.CHA`` of a fixed header."""
    sta = head[8:13].decode("ascii", "replace").strip()
    loc = head[13:15].decode("ascii", "replace").strip()
    cha = head[15:18].decode("ascii", "replace").strip()
    net = head[18:20].decode("ascii", "replace").strip()
    return f"{net}.{sta}.{loc}.{cha}"


def _blockettes(data: bytes, pos: int, order: str) -> tuple[int | None, int | None]:
    """The record length (bytes, blockette 1000) and timing quality (%, blockette 1001) of
    the record at byte ``pos``; None where absent (at most 16 blockettes are followed)."""
    n = len(data)
    quality = None
    reclen = None
    b = struct.unpack_from(order + "H", data, pos + 46)[0]
    seen = 0
    while b and pos + b + 8 <= n and seen < 16:
        btype, nxt = struct.unpack_from(order + "HH", data, pos + b)
        if btype == 1000:
            reclen = 2 ** data[pos + b + 6]
        elif btype == 1001:
            quality = data[pos + b + 4]
        b, seen = nxt, seen + 1
    return reclen, quality


def _start_ns(head: bytes, order: str) -> int:
    """UTC ns of the record's first sample, with the time correction unless the activity
    flags say it is applied."""
    (year, day, hour, minute, sec, _, tenth) = struct.unpack_from(order + "HHBBBBH", head, 20)
    start = _btime_ns(year, day, hour, minute, sec, tenth)
    if not head[36] & 0x02:  # time correction not yet applied
        start += struct.unpack_from(order + "i", head, 40)[0] * 100_000
    return start


def record_headers(data: bytes, source: str) -> list[RecordHeader]:
    """Scan the fixed headers of every whole record (record length from blockette 1000); a
    cut last record is left out (:func:`truncation_finding` reports it).

    Raises
    ------
    IngestError
        A record header that is not one, or a record without blockette 1000 (naming the
        byte offset).
    """
    out = []
    pos = 0
    while pos + FIXED_HEADER <= len(data):
        head = data[pos : pos + FIXED_HEADER]
        order = _byte_order(head, pos, source)
        reclen, quality = _blockettes(data, pos, order)
        if reclen is None:
            raise IngestError(f"{source}: byte offset {pos}: record without blockette 1000")
        if pos + reclen > len(data):
            break
        header = RecordHeader(
            offset=pos,
            nslc=_nslc(head),
            start_ns=_start_ns(head, order),
            n_samples=struct.unpack_from(order + "H", head, 30)[0],
            clock_locked=bool(head[37] & 0x20),
            timing_quality=quality,
            length=reclen,
        )
        out.append(header)
        pos += reclen
    return out


def truncation_finding(data: bytes, headers: list[RecordHeader], rel: str) -> Finding | None:
    """An error finding for bytes after the last whole record (a cut file): obspy skips the
    cut record with a warning, so its samples are missing from the end of the record."""
    end = headers[-1].offset + headers[-1].length if headers else 0
    if end >= len(data):
        return None
    cut = data[end:]
    nsamp = None
    if len(cut) >= FIXED_HEADER:
        order = ">" if 1900 <= struct.unpack_from(">H", cut, 20)[0] <= 2200 else "<"
        nsamp = struct.unpack_from(order + "H", cut, 30)[0]
    lost = f"its {nsamp} samples are" if nsamp is not None else "its samples are"
    return Finding(
        stream=rel,
        check="truncated_record",
        value=float(len(cut)),
        unit="bytes",
        severity="error",
        message=f"byte offset {end}: the last record is cut short ({len(cut)} bytes, not a "
        f"whole record); {lost} missing from the end of the record (file cut in transfer?)",
    )


def join_segments(segments, fs: float, nslc: str, rel: str):
    """Join ``(t0_ns, samples)`` segments of one id on one time axis.

    Samples whose times coincide (within half a sample) with earlier ones must be identical
    and are merged; a difference is an error; a time with no sample is a gap, left empty.

    Parameters
    ----------
    segments : iterable of tuple
        ``(t0_ns, samples)``: first sample's UTC ns and the samples (counts).
    fs : float
        The rate (Hz).
    nslc, rel : str
        The id and the file, for the message.

    Returns
    -------
    t_ns : numpy.ndarray
        int64 UTC ns of every sample kept.
    samples : numpy.ndarray
        The samples on that axis.
    gaps : list of tuple
        ``(t_ns, n_missing)``: the first missing sample's time (UTC ns) and how many are
        missing.
    merged : int
        Overlapping samples merged.

    Raises
    ------
    IngestError
        An overlap whose samples differ.
    """
    step = 1e9 / fs
    times: list[np.ndarray] = []
    values: list[np.ndarray] = []
    gaps, merged = [], 0
    for t0, data in sorted(segments, key=lambda s: s[0]):
        data = np.asarray(data)
        t = sample_times_ns(int(t0), fs, len(data))
        if times:
            prev_t = np.concatenate(times)
            prev_v = np.concatenate(values)
            end = prev_t[-1]
            over = t <= end + step / 2
            if over.any():
                idx = np.searchsorted(prev_t, t[over] - step / 2)
                idx = np.minimum(idx, len(prev_t) - 1)
                hit = np.abs(prev_t[idx] - t[over]) <= step / 2
                if not hit.all() or not np.array_equal(prev_v[idx], data[over]):
                    at = np.datetime64(int(t[over][0]), "ns")
                    raise IngestError(
                        f"{rel}: {nslc}: overlap of {int(over.sum())} samples at {at} whose "
                        "values differ from the earlier record (conflicting overlap)"
                    )
                merged += int(over.sum())
                t, data = t[~over], data[~over]
            if len(t):
                lag = (t[0] - end) / step - 1
                if lag > 0.5:
                    gaps.append((int(end + round(step)), round(lag)))
        if len(t):
            times.append(t)
            values.append(data)
    return np.concatenate(times), np.concatenate(values), gaps, merged


@contextmanager
def mapped_file(path: Path, rel: str) -> Iterator[mmap.mmap]:
    """The file's bytes mapped read-only: the header scan touches only the pages of the
    headers, so a huge file (a sparse one, a disk image) costs no memory until obspy reads it.

    Raises
    ------
    IngestError
        The file cannot be read, or is empty.
    """
    try:
        f = path.open("rb")
    except OSError as exc:
        raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None
    with f:
        if os.fstat(f.fileno()).st_size == 0:
            raise IngestError(f"{rel}: the file is empty")
        try:
            data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        except OSError as exc:
            raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None
        with data:
            yield data


def _obspy_read(path: Path, rel: str):
    """obspy's Stream of the file and the warnings obspy gave reading it.

    Raises
    ------
    IngestError
        obspy cannot read the file.
    """
    import obspy

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            st = obspy.read(str(path), format="MSEED")
    except Exception as exc:  # obspy raises many kinds for a bad file
        raise IngestError(f"{rel}: not a readable miniSEED file: {exc}") from None
    return st, caught


def _file_findings(data: bytes, headers: list[RecordHeader], caught, rel: str) -> list[Finding]:
    """A cut last record, and obspy's warnings as findings (its warning about the cut
    record left out when the cut is reported)."""
    findings: list[Finding] = []
    cut = truncation_finding(data, headers, rel)
    if cut is not None:
        findings.append(cut)
    for w in caught:
        if cut is None or "Last record" not in str(w.message):
            findings.append(
                Finding(
                    stream=rel,
                    check="reader_warning",
                    value=float("nan"),
                    unit="",
                    severity="warning",
                    message=str(w.message),
                )
            )
    return findings


def _traces_by_id(st, sensors: dict, rel: str) -> dict[str, list]:
    """obspy's traces grouped by NSLC id.

    Raises
    ------
    IngestError
        An id has no sensor in the manifest.
    """
    by_id = defaultdict(list)
    for tr in st:
        by_id[tr.id].append(tr)
    unknown = sorted(set(by_id) - set(sensors))
    if unknown:
        raise IngestError(
            f"{rel}: stream(s) {unknown} have no sensor in campaign.toml "
            "(add an [[accelerometers]] entry with that nslc)"
        )
    return by_id


def _segment_rate(traces: list, nslc: str, rel: str) -> float:
    """The one rate of an id's segments (Hz).

    Raises
    ------
    IngestError
        The segments have different rates.
    """
    rates = {float(tr.stats.sampling_rate) for tr in traces}
    if len(rates) > 1:
        raise IngestError(f"{rel}: {nslc}: segments at different rates {sorted(rates)} Hz")
    return rates.pop()


def _join_findings(nslc: str, gaps: list[tuple[int, int]], merged: int) -> list[Finding]:
    """A warning per gap (samples missing after a UTC ns time) and an info finding for
    identical overlapping samples merged."""
    out = [
        Finding(
            stream=nslc,
            check="gap",
            value=float(n_missing),
            unit="samples",
            severity="warning",
            message=f"{n_missing} samples missing after {np.datetime64(int(at), 'ns')} "
            "(kept as a gap, not filled)",
        )
        for at, n_missing in gaps
    ]
    if merged:
        out.append(
            Finding(
                stream=nslc,
                check="overlap",
                value=float(merged),
                unit="samples",
                severity="info",
                message=f"{merged} overlapping samples were identical and merged",
            )
        )
    return out


def _timing_findings(nslc: str, recs: list[RecordHeader]) -> list[Finding]:
    """Warnings for records without GPS clock lock and for a blockette 1001 timing quality
    below 100 %."""
    out = []
    lost = [h for h in recs if not h.clock_locked]
    if lost:
        out.append(
            Finding(
                stream=nslc,
                check="clock_lock",
                value=float(len(lost)),
                unit="records",
                severity="warning",
                message=f"{len(lost)} of {len(recs)} records without GPS clock lock, the first "
                f"at {np.datetime64(lost[0].start_ns, 'ns')}",
            )
        )
    qualities = [h.timing_quality for h in recs if h.timing_quality is not None]
    if qualities and min(qualities) < 100:
        out.append(
            Finding(
                stream=nslc,
                check="timing_quality",
                value=float(min(qualities)),
                unit="%",
                severity="warning",
                message=f"blockette 1001 timing quality down to {min(qualities)} %",
            )
        )
    return out


def _header_meta(recs: list[RecordHeader], sensitivity: float, first_trace) -> dict:
    """What a stream keeps from the manifest and the record headers (sensitivity in counts
    per m/s^2, record counts, the lowest timing quality in %, the encoding)."""
    qualities = [h.timing_quality for h in recs if h.timing_quality is not None]
    stats = first_trace.stats
    return {
        "sensitivity_counts_per_ms2": sensitivity,
        "records": len(recs),
        "clock_locked_records": int(sum(h.clock_locked for h in recs)),
        "timing_quality_min": min(qualities) if qualities else None,
        "encoding": stats.mseed.get("encoding") if "mseed" in stats else None,
    }


def _accel_stream(
    nslc: str, traces: list, headers: list[RecordHeader], sensor: tuple[str, float], rel: str
) -> tuple[Stream, list[Finding]]:
    """One id's stream (counts and m/s^2 through ``sensor = (sensor_id, sensitivity in counts
    per m/s^2)``) and its findings.

    Raises
    ------
    IngestError
        Segments at different rates, or a conflicting overlap.
    """
    fs = _segment_rate(traces, nslc, rel)
    t_ns, counts, gaps, merged = join_segments(
        [(tr.stats.starttime.ns, tr.data) for tr in traces], fs, nslc, rel
    )
    sensor_id, sensitivity = sensor
    recs = [h for h in headers if h.nslc == nslc]
    findings = _join_findings(nslc, gaps, merged) + _timing_findings(nslc, recs)
    stream = Stream(
        stream_id=nslc,
        sensor_id=sensor_id,
        kind="accel",
        t_ns=t_ns,
        raw=np.where(np.isfinite(counts), counts, 0).astype(np.int64),
        value=counts.astype(float) / sensitivity,
        status=np.full(len(counts), "ok", dtype=object),
        unit="m/s^2",
        fs_hz=fs,
        source=rel,
        meta=_header_meta(recs, sensitivity, traces[0]),
    )
    return stream, findings


def read_miniseed(
    path: Path,
    sensors: dict[str, tuple[str, float]],
    *,
    rel: str | None = None,
) -> ReadResult:
    """Read a miniSEED file into one stream per NSLC id.

    Parameters
    ----------
    path : Path
        The file.
    sensors : dict
        ``{nslc: (sensor_id, sensitivity_counts_per_ms2)}`` from the manifest (counts per
        m/s^2).
    rel : str, optional
        The path as named in the campaign.

    Returns
    -------
    ReadResult
        One stream per id (counts, m/s^2, times in UTC ns) and the file's findings.

    Raises
    ------
    IngestError
        For a file obspy cannot read, a conflicting overlap, a stream with no sensor in the
        manifest, or segments of one id with different rates.
    """
    rel = rel or path.name
    with mapped_file(path, rel) as data:
        # every record header is checked before obspy reads the samples: a file that is not
        # miniSEED from some byte on (a sparse file's hole, a disk image) is refused at that
        # byte offset in milliseconds, where obspy would decode all of it first
        headers = record_headers(data, rel)
        st, caught = _obspy_read(path, rel)
        findings = _file_findings(data, headers, caught, rel)
    streams = []
    for nslc, traces in sorted(_traces_by_id(st, sensors, rel).items()):
        stream, stream_findings = _accel_stream(nslc, traces, headers, sensors[nslc], rel)
        streams.append(stream)
        findings.extend(stream_findings)
    return ReadResult(streams=streams, findings=findings)
