"""Accelerometer files whose streams carry no usable id (docs/formats.md section 4b): Kinemetrics
EVT and anything else obspy reads, and SESAME ASCII (SAF); channels map to sensors through the
manifest's ``file`` and ``channel``."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from pipeline.ingest.records import Finding, IngestError, ReadResult, Stream, sample_times_ns

SAF_MAGIC = "SESAME ASCII data format (saf) v. 1"


def _streams(
    rel: str,
    channels: list[tuple[int, int, float, np.ndarray]],
    sensors: dict[int, tuple[str, float]],
    meta: dict[str, object],
) -> ReadResult:
    """Streams for the channels the manifest names; other channels are an error."""
    have = {c for c, *_ in channels}
    unknown = sorted(have - set(sensors))
    if unknown:
        raise IngestError(
            f"{rel}: channel(s) {unknown} have no sensor in campaign.toml "
            f"(add [[accelerometers]] entries with file = {rel!r} and channel = N)"
        )
    missing = sorted(set(sensors) - have)
    if missing:
        raise IngestError(
            f"{rel}: the manifest names channel(s) {missing}, the file has {sorted(have)}"
        )
    streams = []
    for channel, t0_ns, fs, counts in channels:
        sensor_id, sensitivity = sensors[channel]
        raw = np.asarray(counts)
        if not np.issubdtype(raw.dtype, np.integer):
            if not np.all(raw == np.rint(raw)):
                raise IngestError(f"{rel}: channel {channel}: samples are not whole counts")
            raw = np.rint(raw)
        raw = raw.astype(np.int64)
        streams.append(
            Stream(
                f"{rel}#{channel}",
                sensor_id,
                "accel",
                sample_times_ns(t0_ns, fs, len(raw)),
                raw,
                raw / sensitivity,
                np.full(len(raw), "ok", dtype=object),
                "m/s^2",
                fs,
                rel,
                {**meta, "sensitivity_counts_per_ms2": sensitivity},
            )
        )
    return ReadResult(streams, [])


def read_obspy_channels(
    path: Path,
    sensors: dict[int, tuple[str, float]],
    *,
    rel: str | None = None,
    fmt: str | None = None,
) -> ReadResult:
    """A file obspy reads (Kinemetrics EVT by default for ``.evt``), channels by number."""
    import obspy

    rel = rel or path.name
    if path.stat().st_size == 0:
        raise IngestError(f"{rel}: the file is empty")
    fmt = fmt or ("KINEMETRICS_EVT" if path.suffix.lower() == ".evt" else None)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            st = obspy.read(str(path), format=fmt) if fmt else obspy.read(str(path))
    except Exception as exc:
        raise IngestError(
            f"{rel}: obspy cannot read it{f' as {fmt}' if fmt else ''}: {exc}"
        ) from None
    channels = []
    for k, tr in enumerate(st):
        try:
            number = int(tr.stats.channel)
        except ValueError:
            number = k
        channels.append((number, tr.stats.starttime.ns, float(tr.stats.sampling_rate), tr.data))
    return _streams(rel, channels, sensors, {"format": st[0].stats._format})


def read_saf(
    path: Path, sensors: dict[int, tuple[str, float]], *, rel: str | None = None
) -> ReadResult:
    """SESAME ASCII (SAF v. 1): ``KEY = value`` header, a ``####`` line, columns CH0, CH1 ..."""
    rel = rel or path.name
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise IngestError(f"{rel}: cannot read as text: {exc}") from None
    if not lines:
        raise IngestError(f"{rel}: the file is empty")
    if not lines[0].strip().startswith(SAF_MAGIC):
        raise IngestError(f"{rel}: line 1: expected {SAF_MAGIC!r}, found {lines[0][:60]!r}")
    header: dict[str, str] = {}
    body = None
    for i, line in enumerate(lines[1:], start=2):
        if line.startswith("####"):
            body = i
            break
        m = re.match(r"\s*([A-Z0-9_]+)\s*=\s*(.*?)\s*$", line)
        if m:
            header[m.group(1)] = m.group(2)
    if body is None:
        raise IngestError(f"{rel}: no '####' line ending the header")
    for key in ("START_TIME", "SAMP_FREQ", "NDAT"):
        if key not in header:
            raise IngestError(f"{rel}: header key {key} is missing")
    try:
        y, mo, d, h, mi, sec = header["START_TIME"].split()
        whole, _, frac = sec.partition(".")
        t0 = np.datetime64(
            f"{int(y):04d}-{int(mo):02d}-{int(d):02d}T{int(h):02d}:{int(mi):02d}:{int(whole):02d}",
            "ns",
        )
        t0_ns = int(t0.astype(np.int64)) + int((frac + "000000000")[:9])
        fs = float(header["SAMP_FREQ"])
        ndat = int(header["NDAT"])
    except ValueError:
        raise IngestError(
            f"{rel}: START_TIME, SAMP_FREQ or NDAT is malformed: "
            f"{header['START_TIME']!r}, {header['SAMP_FREQ']!r}, {header['NDAT']!r}"
        ) from None
    rows = [ln.split() for ln in lines[body:] if ln.strip()]
    n_ch = len([k for k in header if re.fullmatch(r"CH\d+_ID", k)]) or (len(rows[0]) if rows else 0)
    for i, r in enumerate(rows):
        if len(r) != n_ch:
            raise IngestError(
                f"{rel}: line {body + 1 + i}: {len(r)} columns, the header has {n_ch} channels"
            )
    if len(rows) != ndat:
        raise IngestError(f"{rel}: NDAT = {ndat} but the file has {len(rows)} rows")
    try:
        data = np.array(rows, dtype=float).T
    except ValueError:
        raise IngestError(f"{rel}: a data cell is not a number") from None
    result = _streams(
        rel,
        [(c, t0_ns, fs, data[c]) for c in range(n_ch)],
        sensors,
        {"format": "SAF", "units": header.get("UNITS", "")},
    )
    if header.get("UNITS"):
        result.findings.append(
            Finding(
                rel,
                "saf_units",
                0.0,
                "",
                "info",
                f"UNITS = {header['UNITS']}; converted with the manifest's sensitivity",
            )
        )
    return result


def write_saf(path: Path, t0_ns: int, fs: float, counts: np.ndarray, station: str = "SYN") -> Path:
    """Write a SAF file (counts ``(n_channels, n)``), for tests and synthetic campaigns."""
    sec = t0_ns // 1_000_000_000
    frac = t0_ns % 1_000_000_000
    t = np.datetime64(int(sec), "s").astype(object)
    lines = [
        SAF_MAGIC + "   (this line must not be modified)",
        f"STA_CODE = {station}",
        f"START_TIME = {t.year} {t.month:02d} {t.day:02d} {t.hour:02d} {t.minute:02d} "
        f"{t.second:02d}.{frac:09d}",
        f"SAMP_FREQ = {fs:g}",
        f"NDAT = {counts.shape[1]}",
        *[f"CH{c}_ID = {'VNE'[c] if c < 3 else c}" for c in range(counts.shape[0])],
        "UNITS = counts",
        "####--------------------------------------------",
    ]
    lines += [" ".join(f"{int(v)}" for v in col) for col in counts.T]
    path.write_text("\n".join(lines) + "\n")
    return path
