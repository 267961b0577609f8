"""Micro-Epsilon sensorTOOL CSV export (docs/formats.md section 3b).

Preamble lines, then a header row with ``Epoch time (ms)`` and ``DistanceN (mm)`` columns
(names padded with spaces), separator ``;`` or tab, decimal point or comma.  The epoch column
(the PC clock, UTC ms, jittery, not always monotonic) is authoritative for the start:
``t0 = median(epoch - n / fs)`` and sample n is at ``t0 + n / fs``, fs from the preamble's
measuring rate or else the median epoch step.  A local-time column or the preamble's start
time is only checked against it.  Distances are kept as given (SI) and the 1420's raw code is
recovered from them (it is an integer for every genuine export).
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np

from pipeline.ingest.cbox import parse_utc_ns
from pipeline.ingest.optoncdt import ERRORS, FIRST_ERROR, RESERVE_MAX, mm_to_code
from pipeline.ingest.records import Finding, IngestError, ReadResult, Stream, sample_times_ns

EPOCH = "epoch time (ms)"
DISTANCE = re.compile(r"^distance(\d+)\s*\(mm\)$")
ERROR_WORDS = {
    "no target": "no_target",
    "too close": "too_close",
    "too far": "too_far",
    "laser off": "laser_off",
}


def _number(cell: str, decimal_comma: bool) -> float | None:
    text = cell.strip()
    if decimal_comma:
        text = text.replace(",", ".")
    try:
        return float(text)
    except ValueError:
        return None


def _rate(preamble: list[str]) -> float | None:
    for line in preamble:
        m = re.match(r"\s*measuring rate\s*[;\t]\s*([\d.,]+)\s*(k?)hz", line, re.IGNORECASE)
        if m:
            try:
                rate = float(m.group(1).replace(",", ".")) * (1000.0 if m.group(2) else 1.0)
            except ValueError:
                return None
            return rate if rate > 0 else None
    return None


def _preamble_start(preamble: list[str]) -> str | None:
    for line in preamble:
        m = re.match(r"\s*start\s*[;\t]\s*(\S+)", line, re.IGNORECASE)
        if m:
            return m.group(1)
    return None


def read_sensortool(
    path: Path,
    lasers: dict[int, tuple[str, float]],
    *,
    timezone: str = "UTC",
    rel: str | None = None,
) -> ReadResult:
    """Read a sensorTOOL export into one stream per manifest laser.

    Parameters
    ----------
    path : Path
        The CSV file.
    lasers : dict
        ``{channel: (sensor_id, range_mm)}``; channel N reads column ``DistanceN``.
    timezone : str
        The campaign's zone, to check a local-time column against the epoch.
    rel : str, optional
        The path as the manifest names it.

    Raises
    ------
    IngestError
        Naming the file and line: no header row, no epoch column, a laser without its column,
        a row with the wrong number of cells, an epoch cell that is not a number.
    """
    rel = rel or path.name
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise IngestError(f"{rel}: not UTF-8 text (byte offset {exc.start})") from None
    lines = text.splitlines()
    if not lines:
        raise IngestError(f"{rel}: the file is empty")
    header_at = next((i for i, ln in enumerate(lines) if EPOCH in ln.lower()), None)
    if header_at is None:
        raise IngestError(f"{rel}: no header row with an 'Epoch time (ms)' column")
    header = lines[header_at]
    sep = "\t" if "\t" in header else ";"
    names = [c.strip().strip('"').strip().lower() for c in header.split(sep)]
    epoch_col = names.index(EPOCH)
    dist_cols = {int(m.group(1)): i for i, n in enumerate(names) if (m := DISTANCE.match(n))}
    local_col = next(
        (i for i, n in enumerate(names) if "acquisition time" in n or n == "time"), None
    )
    rows = [ln for ln in lines[header_at + 1 :]]
    while rows and not rows[-1].strip():
        rows.pop()
    if not rows:
        raise IngestError(f"{rel}: a header row but no data rows")
    cells = [r.split(sep) for r in rows]
    for k, c in enumerate(cells):
        if len(c) != len(names):
            raise IngestError(
                f"{rel}: line {header_at + 2 + k}: {len(c)} cells, the header has {len(names)}"
            )
    # decimal comma: a ';' file whose numbers use ','; tab files may use either
    numeric_cols = [epoch_col, *dist_cols.values()]
    seen = "".join(c[j] for c in cells[:200] for j in numeric_cols)
    decimal_comma = sep != "," and "," in seen and "." not in seen
    epoch = np.empty(len(cells))
    for k, c in enumerate(cells):
        v = _number(c[epoch_col], decimal_comma)
        if v is None:
            raise IngestError(
                f"{rel}: line {header_at + 2 + k}: epoch cell {c[epoch_col].strip()!r} "
                "is not a number"
            )
        epoch[k] = v
    preamble = lines[:header_at]
    fs = _rate(preamble)
    findings: list[Finding] = []
    if fs is None:
        step = float(np.median(np.diff(epoch))) if len(epoch) > 1 else 0.0
        if not step > 0:
            raise IngestError(
                f"{rel}: no measuring rate in the preamble and the epoch column does "
                "not advance: the rate cannot be determined"
            )
        fs = 1e3 / step
        findings.append(
            Finding(
                rel,
                "sample_rate",
                fs,
                "Hz",
                "info",
                "no measuring rate in the preamble; rate from the median epoch step",
            )
        )
    n = np.arange(len(epoch))
    base_ms = round(float(epoch[0]))  # keep the big number out of float arithmetic
    t0_ns = base_ms * 1_000_000 + round(float(np.median((epoch - base_ms) - n * 1e3 / fs)) * 1e6)
    t_ns = sample_times_ns(t0_ns, fs, len(epoch))
    jitter = (epoch * 1e6 - t_ns) / 1e6
    findings.append(
        Finding(
            rel,
            "epoch_jitter",
            float(np.abs(jitter).max()),
            "ms",
            "info",
            f"PC clock against the fitted time axis: max {np.abs(jitter).max():.2f} ms",
        )
    )
    back = int(np.count_nonzero(np.diff(epoch) < 0))
    if back:
        findings.append(
            Finding(
                rel,
                "epoch_not_monotonic",
                float(back),
                "steps",
                "warning",
                f"the epoch column goes back {back} times (PC clock); the fitted axis is used",
            )
        )
    findings.extend(_check_local_times(rel, cells, local_col, preamble, t_ns, timezone))
    orphan = sorted(set(dist_cols) - set(lasers))
    if orphan:
        raise IngestError(
            f"{rel}: column(s) {[f'Distance{c} (mm)' for c in orphan]} have no laser in "
            "campaign.toml (add [[lasers]] with that channel)"
        )
    streams = []
    for channel, (sensor_id, range_mm) in sorted(lasers.items()):
        if channel not in dist_cols:
            raise IngestError(
                f"{rel}: no column 'Distance{channel} (mm)' for laser {sensor_id!r} "
                f"(channel = {channel})"
            )
        col = dist_cols[channel]
        d_mm = np.full(len(cells), np.nan)
        status = np.full(len(cells), "ok", dtype=object)
        for k, c in enumerate(cells):
            cell = c[col].strip()
            v = _number(cell, decimal_comma)
            if v is not None and np.isfinite(v):
                d_mm[k] = v
            elif not cell:
                status[k] = "empty"
            elif cell.lower() in ERROR_WORDS:
                status[k] = ERROR_WORDS[cell.lower()]
            elif v is not None:
                status[k] = "not_a_number"
            else:
                status[k] = "not_numeric"
        code = mm_to_code(d_mm, float(range_mm))
        beyond = np.isfinite(code) & (code > RESERVE_MAX)
        for k in np.flatnonzero(beyond):
            v = d_mm[k]
            status[k] = (
                ERRORS.get(int(v), f"error_{int(v)}")
                if v == int(v) and v >= FIRST_ERROR
                else "out_of_range"
            )
        d_mm[beyond] = np.nan
        code[beyond] = np.nan
        raw = np.where(np.isfinite(code), np.rint(np.nan_to_num(code)), -1).astype(np.int64)
        off_grid = np.isfinite(code) & (np.abs(code - np.rint(np.nan_to_num(code))) > 0.05)
        if off_grid.any():
            findings.append(
                Finding(
                    f"{rel}#Distance{channel}",
                    "raw_code",
                    float(off_grid.sum()),
                    "samples",
                    "warning",
                    f"{int(off_grid.sum())} distances are not a whole 1420 code at "
                    f"MR {range_mm:g} mm (raw kept as the nearest code)",
                )
            )
        bad = int(np.count_nonzero(status != "ok"))
        if bad:
            kinds = {s: int(np.count_nonzero(status == s)) for s in set(status) - {"ok"}}
            findings.append(
                Finding(
                    f"{rel}#Distance{channel}",
                    "error_codes",
                    float(bad),
                    "samples",
                    "warning",
                    f"{bad} cells not a distance: {kinds} (NaN with status)",
                )
            )
        streams.append(
            Stream(
                f"{rel}#Distance{channel}",
                sensor_id,
                "laser",
                t_ns,
                raw,
                d_mm / 1e3,
                status,
                "m",
                fs,
                rel,
                {"range_mm": float(range_mm), "epoch_ms": epoch},
            )
        )
    return ReadResult(streams, findings)


def _check_local_times(rel, cells, local_col, preamble, t_ns, timezone) -> list[Finding]:
    out = []
    zone = ZoneInfo(timezone)
    t0 = datetime.fromtimestamp(t_ns[0] / 1e9, UTC)
    start = _preamble_start(preamble)
    if start is not None:
        try:
            start_ns = parse_utc_ns(start, rel)
            diff = (start_ns - t_ns[0]) / 1e9
            sev = "warning" if abs(diff) > 1.0 else "info"
            out.append(
                Finding(
                    rel,
                    "preamble_start",
                    diff,
                    "s",
                    sev,
                    f"preamble start {start} is {diff:+.3f} s from the epoch axis",
                )
            )
        except IngestError:
            out.append(
                Finding(
                    rel,
                    "preamble_start",
                    float("nan"),
                    "s",
                    "warning",
                    f"preamble start {start!r} is not an ISO time",
                )
            )
    if local_col is None:
        return out
    local = cells[0][local_col].strip().replace(",", ".")
    try:
        clock = datetime.strptime(local, "%H:%M:%S.%f").time()
    except ValueError:
        out.append(
            Finding(
                rel,
                "local_time",
                float("nan"),
                "s",
                "warning",
                f"local time {local!r} in the first row is not HH:MM:SS.fff",
            )
        )
        return out
    expected = t0.astimezone(zone)
    seen = datetime.combine(expected.date(), clock, zone)
    diff = (seen - expected).total_seconds()
    diff -= round(diff / 86400) * 86400
    off = abs(diff) > 1.0
    message = (
        f"the local-time column is {diff / 3600:+.2f} h from the epoch in {timezone} "
        "(PC clock zone or daylight-saving setting?); the epoch is used"
        if off
        else f"the local-time column agrees with the epoch in {timezone} ({diff:+.3f} s)"
    )
    out.append(Finding(rel, "local_time", diff, "s", "warning" if off else "info", message))
    return out
