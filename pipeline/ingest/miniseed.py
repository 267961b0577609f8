"""miniSEED 2.4 accelerometer records, through obspy (docs/formats.md section 4a).

One stream per NSLC id, counts as recorded, m/s^2 through the manifest's sensitivity.  The
record headers are scanned once more for what obspy's traces do not keep per record: the
clock-locked flag and blockette 1001's timing quality.  Segments of one id are joined here, not
by obspy's merge (which masks conflicts): a gap stays a gap (no rows for missing samples), an
overlap whose samples are identical is merged, a conflicting one is an error.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.ingest.records import (
    Finding,
    IngestError,
    ReadResult,
    Stream,
    read_file_bytes,
    sample_times_ns,
)


@dataclass(frozen=True)
class RecordHeader:
    """What a record's fixed header and blockettes say about timing."""

    offset: int
    nslc: str
    start_ns: int
    n_samples: int
    clock_locked: bool
    timing_quality: int | None


def _btime_ns(year: int, day: int, hour: int, minute: int, sec: int, tenth_ms: int) -> int:
    days = (np.datetime64(f"{year:04d}-01-01") - np.datetime64("1970-01-01")).astype(int) + day - 1
    return ((int(days) * 86400 + hour * 3600 + minute * 60 + sec) * 10_000 + tenth_ms) * 100_000


def record_headers(data: bytes, source: str) -> list[RecordHeader]:
    """Scan the fixed headers of every record (record length from blockette 1000)."""
    out = []
    pos = 0
    n = len(data)
    while pos + 48 <= n:
        head = data[pos : pos + 48]
        order = ">"
        year = struct.unpack_from(">H", head, 20)[0]
        if not 1900 <= year <= 2200:
            order = "<"
            year = struct.unpack_from("<H", head, 20)[0]
            if not 1900 <= year <= 2200:
                raise IngestError(f"{source}: byte offset {pos}: not a miniSEED record header")
        (_, day, hour, minute, sec, _, tenth) = struct.unpack_from(order + "HHBBBBH", head, 20)
        nsamp = struct.unpack_from(order + "H", head, 30)[0]
        flags_io = head[37]
        first_blockette = struct.unpack_from(order + "H", head, 46)[0]
        correction = struct.unpack_from(order + "i", head, 40)[0]
        sta = head[8:13].decode("ascii", "replace").strip()
        loc = head[13:15].decode("ascii", "replace").strip()
        cha = head[15:18].decode("ascii", "replace").strip()
        net = head[18:20].decode("ascii", "replace").strip()
        quality = None
        reclen = None
        b = first_blockette
        seen = 0
        while b and pos + b + 8 <= n and seen < 16:
            btype, nxt = struct.unpack_from(order + "HH", data, pos + b)
            if btype == 1000:
                reclen = 2 ** data[pos + b + 6]
            elif btype == 1001:
                quality = data[pos + b + 4]
            b, seen = nxt, seen + 1
        if reclen is None:
            raise IngestError(f"{source}: byte offset {pos}: record without blockette 1000")
        if pos + reclen > n:
            raise IngestError(
                f"{source}: byte offset {pos}: the last record is cut short "
                f"({n - pos} of {reclen} bytes)"
            )
        activity = head[36]
        start = _btime_ns(year, day, hour, minute, sec, tenth)
        if not activity & 0x02:  # time correction not yet applied
            start += correction * 100_000
        out.append(
            RecordHeader(
                pos, f"{net}.{sta}.{loc}.{cha}", start, nsamp, bool(flags_io & 0x20), quality
            )
        )
        pos += reclen
    return out


def join_segments(segments, fs: float, nslc: str, rel: str):
    """Join ``(t0_ns, samples)`` segments of one id on one time axis.

    Returns ``(t_ns, samples, gaps, merged)``: samples whose times coincide (within half a
    sample) with earlier ones must be identical and are merged; a difference is an error; a
    time with no sample is a gap, left empty.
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
        ``{nslc: (sensor_id, sensitivity_counts_per_ms2)}`` from the manifest.
    rel : str, optional
        The path as named in the campaign.

    Raises
    ------
    IngestError
        For a file obspy cannot read, a conflicting overlap, a stream with no sensor in the
        manifest, or segments of one id with different rates.
    """
    import obspy

    rel = rel or path.name
    data = read_file_bytes(path, rel)
    try:
        st = obspy.read(str(path), format="MSEED")
    except Exception as exc:  # obspy raises many kinds for a bad file
        raise IngestError(f"{rel}: not a readable miniSEED file: {exc}") from None
    headers = record_headers(data, rel)
    by_id = defaultdict(list)
    for tr in st:
        by_id[tr.id].append(tr)
    unknown = sorted(set(by_id) - set(sensors))
    if unknown:
        raise IngestError(
            f"{rel}: stream(s) {unknown} have no sensor in campaign.toml "
            "(add an [[accelerometers]] entry with that nslc)"
        )
    findings: list[Finding] = []
    streams = []
    for nslc, traces in sorted(by_id.items()):
        rates = {float(tr.stats.sampling_rate) for tr in traces}
        if len(rates) > 1:
            raise IngestError(f"{rel}: {nslc}: segments at different rates {sorted(rates)} Hz")
        fs = rates.pop()
        t_ns, counts, gaps, merged = join_segments(
            [(tr.stats.starttime.ns, tr.data) for tr in traces], fs, nslc, rel
        )
        sensor_id, sensitivity = sensors[nslc]
        for at, n_missing in gaps:
            findings.append(
                Finding(
                    nslc,
                    "gap",
                    float(n_missing),
                    "samples",
                    "warning",
                    f"{n_missing} samples missing after {np.datetime64(int(at), 'ns')} "
                    "(kept as a gap, not filled)",
                )
            )
        if merged:
            findings.append(
                Finding(
                    nslc,
                    "overlap",
                    float(merged),
                    "samples",
                    "info",
                    f"{merged} overlapping samples were identical and merged",
                )
            )
        recs = [h for h in headers if h.nslc == nslc]
        locked = [h.clock_locked for h in recs]
        qualities = [h.timing_quality for h in recs if h.timing_quality is not None]
        meta: dict[str, object] = {
            "sensitivity_counts_per_ms2": sensitivity,
            "records": len(recs),
            "clock_locked_records": int(sum(locked)),
            "timing_quality_min": min(qualities) if qualities else None,
            "encoding": traces[0].stats.mseed.get("encoding")
            if "mseed" in traces[0].stats
            else None,
        }
        if recs and not all(locked):
            lost = [h for h in recs if not h.clock_locked]
            findings.append(
                Finding(
                    nslc,
                    "clock_lock",
                    float(len(lost)),
                    "records",
                    "warning",
                    f"{len(lost)} of {len(recs)} records without GPS clock lock, the first at "
                    f"{np.datetime64(lost[0].start_ns, 'ns')}",
                )
            )
        if qualities and min(qualities) < 100:
            findings.append(
                Finding(
                    nslc,
                    "timing_quality",
                    float(min(qualities)),
                    "%",
                    "warning",
                    f"blockette 1001 timing quality down to {min(qualities)} %",
                )
            )
        value = counts.astype(float) / sensitivity
        status = np.full(len(counts), "ok", dtype=object)
        streams.append(
            Stream(
                nslc,
                sensor_id,
                "accel",
                t_ns,
                counts.astype(np.int64),
                value,
                status,
                "m/s^2",
                fs,
                rel,
                meta,
            )
        )
    return ReadResult(streams, findings)
