"""Writers of the field formats, the inverses of :mod:`pipeline.ingest`'s readers.

They write what the instruments write (raw codes, counts, the PC's epoch column), including
the flaws a reader must survive on request: a garbage prefix, a truncated end, counter gaps
and wraps, jitter, decimal commas, a wrong-zone local-time column.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np

from pipeline.ingest.cbox import HEADER, PREAMBLE


def iso_utc(t_ns: int) -> str:
    """``2021-05-12T11:31:05.000Z`` (millisecond precision when exact, else ns)."""
    sec, frac = divmod(int(t_ns), 1_000_000_000)
    base = datetime.fromtimestamp(sec, UTC).strftime("%Y-%m-%dT%H:%M:%S")
    digits = f"{frac:09d}"
    return f"{base}.{digits[:3] if digits[3:] == '000000' else digits}Z"


def cbox_bytes(
    codes: np.ndarray,
    counter0: int,
    *,
    frames_per_packet: int = 10,
    gaps: dict[int, int] | None = None,
    order: int = 2420074,
    serial: int = 20400069,
) -> bytes:
    """Packets of frames (``codes``: ``(n_frames, n_values)`` uint32) from ``counter0``.

    ``gaps`` maps a frame index to a number of counter steps skipped before it (the frames
    between were lost); counters wrap modulo 2^32.
    """
    codes = np.asarray(codes, dtype="<u4")
    n_frames, n_values = codes.shape
    gaps = gaps or {}
    out = bytearray()
    counter = counter0
    k = 0
    while k < n_frames:
        counter += gaps.get(k, 0)
        m = min(frames_per_packet, n_frames - k)
        for j in range(1, m):  # a gap starts a new packet
            if k + j in gaps:
                m = j
                break
        out += HEADER.pack(PREAMBLE, order, serial, 0x40000005, 0, 4 * n_values, m, counter % 2**32)
        out += codes[k : k + m].tobytes()
        counter += m
        k += m
    return bytes(out)


def write_cbox(
    path: Path,
    codes: np.ndarray,
    *,
    t0_ns: int,
    counter0: int,
    fs_hz: float = 1000.0,
    values: Sequence[str] = ("S1", "S2"),
    range_mm: float = 50.0,
    prefix: bytes = b"",
    truncate: int = 0,
    gaps: dict[int, int] | None = None,
    frames_per_packet: int = 10,
) -> Path:
    """Write ``*.cbox.bin`` and its sidecar; returns the ``.bin`` path."""
    data = prefix + cbox_bytes(codes, counter0, frames_per_packet=frames_per_packet, gaps=gaps)
    if truncate:
        data = data[:-truncate]
    path.write_bytes(data)
    sidecar = {
        "values": list(values),
        "fs_hz": fs_hz,
        "t0_utc": iso_utc(t0_ns),
        "counter0": counter0,
        "sensors": {v: {"range_mm": range_mm} for v in values},
    }
    path.with_name(path.name.removesuffix(".bin") + ".json").write_text(
        json.dumps(sidecar, indent=1)
    )
    return path


def write_sensortool(
    path: Path,
    distances_mm: Sequence[np.ndarray],
    *,
    t0_ns: int,
    fs_hz: float = 1000.0,
    timezone: str = "Europe/Rome",
    sep: str = ";",
    decimal_comma: bool = True,
    jitter_ms: float = 0.0,
    clock_offset_h: float = 0.0,
    rng: np.random.Generator | None = None,
    cells: dict[tuple[int, int], str] | None = None,
    rate_line: bool = True,
) -> Path:
    """A sensorTOOL export: preamble, header, local time, jittered epoch, DistanceN columns.

    ``clock_offset_h`` shifts the local-time column (a PC clock on the wrong zone);
    ``cells`` overrides single cells ``(row, channel index) -> text`` (error words, blanks).
    """
    rng = rng or np.random.default_rng(0)
    n = len(distances_mm[0])
    t_ms = t0_ns / 1e6 + np.arange(n) * 1e3 / fs_hz
    epoch = t_ms + (rng.uniform(-jitter_ms, jitter_ms, n) if jitter_ms else 0.0)
    zone = ZoneInfo(timezone)

    def num(x: float, digits: int) -> str:
        text = f"{x:.{digits}f}"
        return text.replace(".", ",") if decimal_comma else text

    start_local = datetime.fromtimestamp(t0_ns / 1e9, UTC).astimezone(zone)
    lines = [
        "optoNCDT ILD1420 measurement protocol",
        "sensorTOOL 1.8.0",
        f"Sensor{sep}ILD1420-50",
        *([f"Measuring rate{sep}{fs_hz / 1000:g} kHz"] if rate_line else []),
        f"Start{sep}{start_local.isoformat(timespec='seconds')}",
        "",
        sep.join(
            ["  Acquisition time  ", "  Epoch time (ms)  "]
            + [f"  Distance{i + 1} (mm)  " for i in range(len(distances_mm))]
        ),
    ]
    cells = cells or {}
    for k in range(n):
        local = datetime.fromtimestamp(t_ms[k] / 1e3 + clock_offset_h * 3600, UTC).astimezone(zone)
        clock = (
            local.strftime("%H:%M:%S")
            + ("," if decimal_comma else ".")
            + f"{local.microsecond // 1000:03d}"
        )
        row = [clock, num(epoch[k], 1)]
        for c, d in enumerate(distances_mm):
            row.append(cells.get((k, c), num(d[k], 5)))
        lines.append(sep.join(row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_miniseed(
    path: Path,
    traces: Sequence[tuple[str, int, float, np.ndarray]],
    *,
    timing_quality: int = 100,
    clock_locked: bool = True,
    reclen: int = 512,
) -> Path:
    """miniSEED 2.4, Steim2: ``traces`` of ``(nslc, t0_ns, fs_hz, int32 counts)``; segments
    of one id may overlap or leave gaps.  Sets blockette 1001's timing quality and the
    clock-locked flag of every record."""
    from obspy import Stream, Trace, UTCDateTime

    st = Stream()
    for nslc, t0_ns, fs, counts in traces:
        net, sta, loc, cha = nslc.split(".")
        tr = Trace(
            np.asarray(counts, dtype=np.int32),
            header={
                "network": net,
                "station": sta,
                "location": loc,
                "channel": cha,
                "sampling_rate": fs,
                "starttime": UTCDateTime(ns=int(t0_ns)),
            },
        )
        tr.stats.mseed = {"blkt1001": {"timing_quality": timing_quality}, "dataquality": "D"}
        st.append(tr)
    st.write(str(path), format="MSEED", encoding="STEIM2", reclen=reclen)
    if clock_locked:
        data = bytearray(path.read_bytes())
        for pos in range(0, len(data), reclen):
            data[pos + 37] |= 0x20
        path.write_bytes(bytes(data))
    return path


def laser_codes(d_mm: np.ndarray, range_mm: float = 50.0) -> np.ndarray:
    """Nearest 1420 codes of distances (mm from the start of the range)."""
    from pipeline.ingest.optoncdt import mm_to_code

    return np.rint(mm_to_code(d_mm, range_mm)).astype(np.uint32)
