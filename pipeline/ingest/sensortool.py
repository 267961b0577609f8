"""Micro-Epsilon sensorTOOL CSV export (docs/formats.md section 3b).

Preamble lines, then a header row with ``Epoch time (ms)`` and ``DistanceN (mm)`` columns
(names padded with spaces), separator ``;`` or tab, decimal point or comma.  The epoch column
(the PC clock, UTC ms, jittery, not always monotonic) is authoritative for the start:
``t0 = median(epoch - n / fs)`` and sample n is at ``t0 + n / fs``, fs from the preamble's
measuring rate or else the median epoch step.  A local-time column or the preamble's start
time is only checked against it.  Distances are kept as given (SI) and the 1420's raw code is
recovered from them (it is an integer for every genuine export).

:func:`read_sensortool` runs the steps in file order: :func:`_read_lines`, :func:`_find_header`,
:func:`_columns`, :func:`_data_rows`, :func:`_split_cells`, :func:`_epoch_ms`,
:func:`_sample_rate`, :func:`_fit_time_axis`, the clock checks, then one
:func:`_laser_stream` per manifest laser.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np

from pipeline.ingest.cbox import parse_utc_ns
from pipeline.ingest.optoncdt import CODE_BITS, ERRORS, FIRST_ERROR, RESERVE_MAX, mm_to_code
from pipeline.ingest.records import (
    Finding,
    IngestError,
    ReadResult,
    Stream,
    first_offset,
    sample_times_ns,
)

EPOCH = "epoch time (ms)"
DISTANCE = re.compile(r"^distance(\d+)\s*\(mm\)$")
ERROR_WORDS = {
    "no target": "no_target",
    "too close": "too_close",
    "too far": "too_far",
    "laser off": "laser_off",
}

#: The PC clock's epoch may stray this far from the fitted time axis (ms): sensorTOOL stamps
#: rows with the PC clock, whose jitter is a few ms (a 15.6 ms Windows tick at worst); a row
#: farther off is not on this record's time axis (reversed, spliced or mis-rated).
JITTER_LIMIT_MS = 50.0
#: Declared rate against the epoch column's rate: PC clocks drift by ppm, so 1 % is a
#: wrong declaration (a 2 kHz preamble on 1 kHz data), not drift.
RATE_LIMIT = 0.01


@dataclass(frozen=True)
class _Columns:
    """Where the header row puts each column (0-based cell indices).

    Attributes
    ----------
    count : int
        Cells in the header row (every data row must have as many).
    epoch : int
        The ``Epoch time (ms)`` column.
    distance : dict
        Channel N -> the ``DistanceN (mm)`` column.
    local : int or None
        The local-time column (``Acquisition time`` or ``Time``), if any.
    """

    count: int
    epoch: int
    distance: dict[int, int]
    local: int | None


@dataclass(frozen=True)
class _Table:
    """The data rows split into cells, and how to read their numbers.

    Attributes
    ----------
    cells : list of list of str
        One list of cells per data row (repeated rows left out).
    first_line : int
        The 1-based file line of ``cells[0]``; messages number row k ``first_line + k``
        (after a repeated row left out, one less than its line in the file).
    decimal_comma : bool
        Whether numbers are written with a decimal comma.
    """

    cells: list[list[str]]
    first_line: int
    decimal_comma: bool


def _separator(header: str) -> str:
    """``\\t``, ``;`` or ``,`` (a comma-separated export with decimal points)."""
    if "\t" in header:
        return "\t"
    if ";" in header or "," not in header:
        return ";"
    return ","


def _drop_repeated_rows(rows: list[str]) -> tuple[list[str], int]:
    """The rows without those that repeat an earlier row exactly, and how many were left out."""
    seen: set[str] = set()
    keep = []
    for r in rows:
        key = r.strip()
        if key in seen:
            continue
        seen.add(key)
        keep.append(r)
    return keep, len(rows) - len(keep)


def _number(cell: str, decimal_comma: bool) -> float | None:
    """The cell's number, or None when it is not one."""
    text = cell.strip()
    if decimal_comma:
        text = text.replace(",", ".")
    try:
        return float(text)
    except ValueError:
        return None


def _rate(preamble: list[str]) -> float | None:
    """The preamble's ``Measuring rate`` (Hz), or None when absent, unreadable or not > 0."""
    for line in preamble:
        m = re.match(r"\s*measuring rate\s*[;\t,]\s*([\d.,]+)\s*(k?)hz", line, re.IGNORECASE)
        if m:
            try:
                rate = float(m.group(1).replace(",", ".")) * (1000.0 if m.group(2) else 1.0)
            except ValueError:
                return None
            return rate if rate > 0 else None
    return None


def _preamble_start(preamble: list[str]) -> str | None:
    """The preamble's ``Start`` value as written, or None."""
    for line in preamble:
        m = re.match(r"\s*start\s*[;\t,]\s*(\S+)", line, re.IGNORECASE)
        if m:
            return m.group(1)
    return None


def _read_lines(path: Path, rel: str) -> list[str]:
    """The file's lines (UTF-8, a byte-order mark dropped).

    Raises
    ------
    IngestError
        The file cannot be read, holds a NUL byte (no export does; a sparse file's hole, found
        in chunks before the whole file is read), is not UTF-8 (naming the byte offset) or is
        empty.
    """
    nul = first_offset(path, rel, b"\0")
    if nul >= 0:
        raise IngestError(
            f"{rel}: not text: a NUL byte at byte offset {nul} (a sparse or damaged file?)"
        )
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise IngestError(f"{rel}: not UTF-8 text (byte offset {exc.start})") from None
    lines = text.splitlines()
    if not lines:
        raise IngestError(f"{rel}: the file is empty")
    return lines


def _find_header(lines: list[str], rel: str) -> int:
    """Index of the header row: the first line naming the epoch column.

    Raises
    ------
    IngestError
        No line names it.
    """
    header_at = next((i for i, ln in enumerate(lines) if EPOCH in ln.lower()), None)
    if header_at is None:
        raise IngestError(f"{rel}: no header row with an 'Epoch time (ms)' column")
    return header_at


def _columns(header: str, sep: str, rel: str) -> _Columns:
    """The epoch, distance and local-time columns of the header row.

    Raises
    ------
    IngestError
        No cell of the header row is the epoch column itself.
    """
    names = [c.strip().strip('"').strip().lower() for c in header.split(sep)]
    if EPOCH not in names:
        raise IngestError(
            f"{rel}: the header row has no cell 'Epoch time (ms)' (its cells: {names})"
        )
    return _Columns(
        count=len(names),
        epoch=names.index(EPOCH),
        distance={int(m.group(1)): i for i, n in enumerate(names) if (m := DISTANCE.match(n))},
        local=next(
            (i for i, n in enumerate(names) if "acquisition time" in n or n == "time"), None
        ),
    )


def _data_rows(lines: list[str], header_at: int, rel: str) -> list[str]:
    """The lines after the header row, trailing blank lines dropped.

    Raises
    ------
    IngestError
        No data row is left.
    """
    rows = list(lines[header_at + 1 :])
    while rows and not rows[-1].strip():
        rows.pop()
    if not rows:
        raise IngestError(f"{rel}: a header row but no data rows")
    return rows


def _repeated_rows_finding(rel: str, repeated: int) -> Finding:
    """The error for rows left out because they repeat earlier rows."""
    return Finding(
        stream=rel,
        check="repeated_rows",
        value=float(repeated),
        unit="rows",
        severity="error",
        message=f"{repeated} rows repeat earlier rows exactly (same time and values; the data "
        "written twice?): left out of the record",
    )


def _split_cells(rows: list[str], sep: str, columns: _Columns, header_at: int, rel: str) -> _Table:
    """The rows split at ``sep``, each with the header's number of cells.

    The decimal comma is recognised on the first 200 rows: a non-``,`` file whose epoch and
    distance cells hold ``,`` and no ``.``.

    Raises
    ------
    IngestError
        A row has another number of cells than the header (naming the line).
    """
    first_line = header_at + 2
    cells = [r.split(sep) for r in rows]
    for k, c in enumerate(cells):
        if len(c) != columns.count:
            raise IngestError(
                f"{rel}: line {first_line + k}: {len(c)} cells, the header has {columns.count}"
            )
    numeric_cols = [columns.epoch, *columns.distance.values()]
    seen = "".join(c[j] for c in cells[:200] for j in numeric_cols)
    decimal_comma = sep != "," and "," in seen and "." not in seen
    return _Table(cells=cells, first_line=first_line, decimal_comma=decimal_comma)


def _epoch_ms(table: _Table, col: int, rel: str) -> np.ndarray:
    """The epoch column (UTC ms, the PC clock).

    Raises
    ------
    IngestError
        An epoch cell is not a number (naming the line and the cell).
    """
    epoch = np.empty(len(table.cells))
    for k, c in enumerate(table.cells):
        v = _number(c[col], table.decimal_comma)
        if v is None:
            raise IngestError(
                f"{rel}: line {table.first_line + k}: epoch cell {c[col].strip()!r} is not a number"
            )
        epoch[k] = v
    return epoch


def _sample_rate(
    preamble: list[str], epoch: np.ndarray, rel: str
) -> tuple[float, bool, list[Finding]]:
    """The rate of the time axis.

    Returns
    -------
    fs : float
        The preamble's measuring rate, else ``1e3 / median epoch step`` (Hz).
    declared : bool
        Whether ``fs`` is the preamble's.
    findings : list of Finding
        An info finding when the rate comes from the epoch column.

    Raises
    ------
    IngestError
        No measuring rate and the epoch column does not advance.
    """
    fs = _rate(preamble)
    if fs is not None:
        return fs, True, []
    step = float(np.median(np.diff(epoch))) if len(epoch) > 1 else 0.0
    if not step > 0:
        raise IngestError(
            f"{rel}: no measuring rate in the preamble and the epoch column does "
            "not advance: the rate cannot be determined"
        )
    fs = 1e3 / step
    info = Finding(
        stream=rel,
        check="sample_rate",
        value=fs,
        unit="Hz",
        severity="info",
        message="no measuring rate in the preamble; rate from the median epoch step",
    )
    return fs, False, [info]


def _fit_time_axis(epoch: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """The sample times ``t0 + n / fs`` with ``t0 = median(epoch - n / fs)``.

    Parameters
    ----------
    epoch : numpy.ndarray
        The epoch column (UTC ms).
    fs : float
        The rate (Hz).

    Returns
    -------
    t_ns : numpy.ndarray
        int64 UTC ns of every sample.
    jitter_ms : numpy.ndarray
        Epoch minus the fitted axis (ms).
    """
    n = np.arange(len(epoch))
    base_ms = round(float(epoch[0]))  # keep the big number out of float arithmetic
    t0_ns = base_ms * 1_000_000 + round(float(np.median((epoch - base_ms) - n * 1e3 / fs)) * 1e6)
    t_ns = sample_times_ns(t0_ns, fs, len(epoch))
    return t_ns, (epoch * 1e6 - t_ns) / 1e6


def _clock_findings(rel: str, epoch: np.ndarray, jitter_ms: np.ndarray) -> list[Finding]:
    """The PC clock's largest stray from the fitted axis (ms), and a warning for every step
    back of the epoch column."""
    out = [
        Finding(
            stream=rel,
            check="epoch_jitter",
            value=float(np.abs(jitter_ms).max()),
            unit="ms",
            severity="info",
            message=f"PC clock against the fitted time axis: max {np.abs(jitter_ms).max():.2f} ms",
        )
    ]
    back = int(np.count_nonzero(np.diff(epoch) < 0))
    if back:
        out.append(
            Finding(
                stream=rel,
                check="epoch_not_monotonic",
                value=float(back),
                unit="steps",
                severity="warning",
                message=f"the epoch column goes back {back} times (PC clock); the fitted axis "
                "is used",
            )
        )
    return out


def _backwards_finding(rel: str, slope_ms: float) -> Finding:
    """The error for an epoch column whose median slope is not positive (ms per row)."""
    return Finding(
        stream=rel,
        check="time_backwards",
        value=slope_ms,
        unit="ms/row",
        severity="error",
        message=f"the epoch column runs backwards ({slope_ms:+.3f} ms per row: rows in reverse "
        "time order?); every sample is held back from analysis",
    )


def _declared_rate_finding(rel: str, fs: float, data_fs: float) -> Finding:
    """The error for a declared rate ``fs`` unlike the epoch column's ``data_fs`` (Hz)."""
    return Finding(
        stream=rel,
        check="declared_rate",
        value=data_fs,
        unit="Hz",
        severity="error",
        message=f"the preamble's measuring rate {fs:g} Hz disagrees with the epoch column's "
        f"{data_fs:.6g} Hz; every sample is held back from analysis",
    )


def _jumps_finding(rel: str, jumps: int) -> Finding:
    """The error for ``jumps`` steps back by more than the jitter limit."""
    return Finding(
        stream=rel,
        check="time_backwards",
        value=float(jumps),
        unit="steps",
        severity="error",
        message=f"the epoch column jumps back by more than {JITTER_LIMIT_MS:g} ms {jumps} "
        "times (rows out of order or spliced records)",
    )


def _off_axis_finding(rel: str, off: np.ndarray, jitter_ms: np.ndarray) -> Finding:
    """The error for the rows ``off`` the fitted axis by more than the jitter limit."""
    return Finding(
        stream=rel,
        check="epoch_off_axis",
        value=float(off.sum()),
        unit="samples",
        severity="error",
        message=f"{int(off.sum())} rows are more than {JITTER_LIMIT_MS:g} ms from the fitted "
        f"time axis (up to {np.abs(jitter_ms).max():.0f} ms); they are held back "
        "from analysis",
    )


def time_axis_checks(
    rel: str, epoch: np.ndarray, jitter_ms: np.ndarray, fs: float, declared: bool
) -> tuple[list[Finding], np.ndarray]:
    """Errors for an epoch column that runs backwards, disagrees with the declared rate or
    strays from the fitted axis; and per row ``"ok"`` or why the sample is held back.

    Parameters
    ----------
    rel : str
        The file, for the findings.
    epoch : numpy.ndarray
        The epoch column (UTC ms).
    jitter_ms : numpy.ndarray
        Epoch minus the fitted time axis (ms).
    fs : float
        The rate of the fitted axis (Hz).
    declared : bool
        Whether ``fs`` is the preamble's measuring rate (else the median epoch step's).

    Returns
    -------
    findings : list of Finding
        The errors (none for a clean export).
    held : numpy.ndarray
        Per row, ``"ok"`` or the status of a sample held back (value NaN, raw kept).
    """
    held = np.full(len(epoch), "ok", dtype=object)
    half = len(epoch) // 2
    # robust to a stray block: the median over rows half a record apart
    slope_ms = float(np.median((epoch[half:] - epoch[:-half]) / half)) if half else 1e3 / fs
    if slope_ms <= 0:
        held[:] = "time_backwards"
        return [_backwards_finding(rel, slope_ms)], held
    data_fs = 1e3 / slope_ms
    if declared and abs(fs / data_fs - 1) > RATE_LIMIT:
        held[:] = "rate_mismatch"
        return [_declared_rate_finding(rel, fs, data_fs)], held
    out: list[Finding] = []
    jumps = int(np.count_nonzero(np.diff(epoch) < -JITTER_LIMIT_MS))
    if jumps:
        out.append(_jumps_finding(rel, jumps))
    off = np.abs(jitter_ms) > JITTER_LIMIT_MS
    if off.any():
        held[off] = "off_time_axis"
        out.append(_off_axis_finding(rel, off, jitter_ms))
    return out, held


def _preamble_start_finding(rel: str, start: str, t0_ns: int) -> Finding:
    """The preamble's start time against the first sample's (s; a warning beyond 1 s)."""
    try:
        start_ns = parse_utc_ns(start, rel)
    except IngestError:
        return Finding(
            stream=rel,
            check="preamble_start",
            value=float("nan"),
            unit="s",
            severity="warning",
            message=f"preamble start {start!r} is not an ISO time",
        )
    diff = (start_ns - t0_ns) / 1e9
    return Finding(
        stream=rel,
        check="preamble_start",
        value=diff,
        unit="s",
        severity="warning" if abs(diff) > 1.0 else "info",
        message=f"preamble start {start} is {diff:+.3f} s from the epoch axis",
    )


def _local_time_finding(rel: str, local: str, t0: datetime, zone: ZoneInfo) -> Finding:
    """The first row's local time against the first sample's ``t0`` in ``zone`` (s, modulo
    a day; a warning beyond 1 s)."""
    timezone = zone.key
    try:
        clock = datetime.strptime(local, "%H:%M:%S.%f").time()
    except ValueError:
        return Finding(
            stream=rel,
            check="local_time",
            value=float("nan"),
            unit="s",
            severity="warning",
            message=f"local time {local!r} in the first row is not HH:MM:SS.fff",
        )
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
    return Finding(
        stream=rel,
        check="local_time",
        value=diff,
        unit="s",
        severity="warning" if off else "info",
        message=message,
    )


def _check_local_times(
    rel: str,
    table: _Table,
    local_col: int | None,
    preamble: list[str],
    t_ns: np.ndarray,
    timezone: str,
) -> list[Finding]:
    """The preamble's start time and the first row's local time, each against the first
    sample's time (s); both are checks only, the epoch axis stays."""
    zone = ZoneInfo(timezone)
    t0 = datetime.fromtimestamp(t_ns[0] / 1e9, UTC)
    out = []
    start = _preamble_start(preamble)
    if start is not None:
        out.append(_preamble_start_finding(rel, start, t_ns[0]))
    if local_col is not None:
        local = table.cells[0][local_col].strip().replace(",", ".")
        out.append(_local_time_finding(rel, local, t0, zone))
    return out


def _check_orphans(rel: str, distance: dict[int, int], lasers: dict) -> None:
    """Raise an :class:`IngestError` for ``DistanceN`` columns no manifest laser reads."""
    orphan = sorted(set(distance) - set(lasers))
    if orphan:
        raise IngestError(
            f"{rel}: column(s) {[f'Distance{c} (mm)' for c in orphan]} have no laser in "
            "campaign.toml (add [[lasers]] with that channel)"
        )


def _distance_cells(table: _Table, col: int) -> tuple[np.ndarray, np.ndarray]:
    """The distances of one column (mm; NaN where a cell is not a finite number) and per row
    ``"ok"`` or what the cell holds instead (``empty``, an error word, ``not_a_number`` for
    inf/nan, ``not_numeric``)."""
    d_mm = np.full(len(table.cells), np.nan)
    status = np.full(len(table.cells), "ok", dtype=object)
    for k, c in enumerate(table.cells):
        cell = c[col].strip()
        v = _number(cell, table.decimal_comma)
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
    return d_mm, status


def _codes(d_mm: np.ndarray, status: np.ndarray, range_mm: float) -> np.ndarray:
    """The 1420's real-valued code of every distance (mm, measuring range ``range_mm``).

    A code beyond the reserve is not a distance: ``d_mm`` and the code become NaN (in
    place) and ``status`` names the 1420 error the written value is, or ``out_of_range``.
    """
    code = mm_to_code(d_mm, range_mm)
    beyond = np.isfinite(code) & (code > RESERVE_MAX)
    for k in np.flatnonzero(beyond):
        v = d_mm[k]
        status[k] = (
            ERRORS.get(int(v), f"error_{int(v)}")
            if v == int(v) and FIRST_ERROR <= v <= CODE_BITS
            else "out_of_range"
        )
    d_mm[beyond] = np.nan
    code[beyond] = np.nan
    return code


def _off_grid_finding(stream: str, off_grid: np.ndarray, range_mm: float) -> Finding:
    """The warning for distances that are not a whole 1420 code."""
    return Finding(
        stream=stream,
        check="raw_code",
        value=float(off_grid.sum()),
        unit="samples",
        severity="warning",
        message=f"{int(off_grid.sum())} distances are not a whole 1420 code at "
        f"MR {range_mm:g} mm (raw kept as the nearest code)",
    )


def _error_codes_finding(stream: str, status: np.ndarray, hold: np.ndarray) -> Finding | None:
    """The warning for cells that are not a distance (samples held back not counted)."""
    bad = int(np.count_nonzero((status != "ok") & ~hold))
    if not bad:
        return None
    kinds = {s: int(np.count_nonzero(status == s)) for s in sorted(set(status[~hold]) - {"ok"})}
    return Finding(
        stream=stream,
        check="error_codes",
        value=float(bad),
        unit="samples",
        severity="warning",
        message=f"{bad} cells not a distance: {kinds} (NaN with status)",
    )


def _laser_stream(
    rel: str,
    channel: int,
    laser: tuple[str, float],
    table: _Table,
    columns: _Columns,
    axis: tuple[np.ndarray, np.ndarray, float, np.ndarray],
) -> tuple[Stream, list[Finding]]:
    """One laser's stream and its findings.

    Parameters
    ----------
    rel : str
        The file, for the stream id and the messages.
    channel : int
        The laser's channel N (column ``DistanceN (mm)``).
    laser : tuple
        ``(sensor_id, range_mm)``: the manifest's id and measuring range (mm).
    table, columns
        The parsed rows and where the columns are.
    axis : tuple
        ``(t_ns, epoch_ms, fs_hz, held)``: sample times (UTC ns), the epoch column (UTC ms),
        the rate (Hz) and per row ``"ok"`` or why the sample is held back.

    Raises
    ------
    IngestError
        The file has no column for the channel.
    """
    sensor_id, range_mm = laser
    if channel not in columns.distance:
        raise IngestError(
            f"{rel}: no column 'Distance{channel} (mm)' for laser {sensor_id!r} "
            f"(channel = {channel})"
        )
    t_ns, epoch, fs, held = axis
    stream_id = f"{rel}#Distance{channel}"
    d_mm, status = _distance_cells(table, columns.distance[channel])
    code = _codes(d_mm, status, float(range_mm))
    raw = np.where(np.isfinite(code), np.rint(np.nan_to_num(code)), -1).astype(np.int64)
    hold = held != "ok"
    status[hold] = held[hold]
    d_mm[hold] = np.nan  # kept as raw, held back from analysis
    findings = []
    off_grid = np.isfinite(code) & (np.abs(code - np.rint(np.nan_to_num(code))) > 0.05)
    if off_grid.any():
        findings.append(_off_grid_finding(stream_id, off_grid, range_mm))
    errors = _error_codes_finding(stream_id, status, hold)
    if errors is not None:
        findings.append(errors)
    stream = Stream(
        stream_id=stream_id,
        sensor_id=sensor_id,
        kind="laser",
        t_ns=t_ns,
        raw=raw,
        value=d_mm / 1e3,
        status=status,
        unit="m",
        fs_hz=fs,
        source=rel,
        meta={"range_mm": float(range_mm), "epoch_ms": epoch},
    )
    return stream, findings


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
        ``{channel: (sensor_id, range_mm)}``; channel N reads column ``DistanceN``; the
        measuring range in mm.
    timezone : str
        The campaign's zone, to check a local-time column against the epoch.
    rel : str, optional
        The path as the manifest names it.

    Returns
    -------
    ReadResult
        One stream per laser (distance in m, times in UTC ns) and the file's findings.

    Raises
    ------
    IngestError
        Naming the file and line: no header row, no epoch column, a laser without its column,
        a row with the wrong number of cells, an epoch cell that is not a number.
    """
    rel = rel or path.name
    lines = _read_lines(path, rel)
    header_at = _find_header(lines, rel)
    sep = _separator(lines[header_at])
    columns = _columns(lines[header_at], sep, rel)
    rows, repeated = _drop_repeated_rows(_data_rows(lines, header_at, rel))
    findings = [_repeated_rows_finding(rel, repeated)] if repeated else []
    table = _split_cells(rows, sep, columns, header_at, rel)
    epoch = _epoch_ms(table, columns.epoch, rel)
    preamble = lines[:header_at]
    fs, declared, rate_info = _sample_rate(preamble, epoch, rel)
    findings.extend(rate_info)
    t_ns, jitter = _fit_time_axis(epoch, fs)
    findings.extend(_clock_findings(rel, epoch, jitter))
    time_findings, held = time_axis_checks(rel, epoch, jitter, fs, declared)
    findings.extend(time_findings)
    findings.extend(_check_local_times(rel, table, columns.local, preamble, t_ns, timezone))
    _check_orphans(rel, columns.distance, lasers)
    streams = []
    for channel, laser in sorted(lasers.items()):
        stream, stream_findings = _laser_stream(
            rel, channel, laser, table, columns, (t_ns, epoch, fs, held)
        )
        streams.append(stream)
        findings.extend(stream_findings)
    return ReadResult(streams=streams, findings=findings)
