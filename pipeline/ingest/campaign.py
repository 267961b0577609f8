"""Read a whole campaign folder: every file through its reader, every problem reported.

This is a plain function from a folder to data (streams, findings, file hashes); writing to the
store is :mod:`storage`'s job.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.ingest.qa import chain_offsets, rate_findings
from pipeline.ingest.readers import ReadContext, Reader, reader_for
from pipeline.ingest.records import Finding, IngestError, ReadResult, Stream, datetime_ns
from schemas.campaign import Manifest, load_manifest


@dataclass(frozen=True)
class FileInfo:
    """One input file: path relative to the campaign, content hash, kind and samples read."""

    path: str
    sha256: str
    kind: str
    samples: int


@dataclass
class Campaign:
    """Everything read from a campaign folder."""

    folder: Path
    manifest: Manifest
    streams: list[Stream]
    findings: list[Finding]
    files: list[FileInfo] = field(default_factory=list)

    @property
    def id(self) -> str:
        """The campaign id."""
        return self.manifest.campaign.id

    @property
    def input_hash(self) -> str:
        """SHA-256 over the sorted (path, sha256) of every input file."""
        h = hashlib.sha256()
        for f in sorted(self.files, key=lambda f: f.path):
            h.update(f"{f.path}\0{f.sha256}\n".encode())
        return h.hexdigest()


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _inside(folder: Path, path: Path) -> bool:
    """Whether a path, its links followed, stays inside the campaign folder."""
    return path.resolve().is_relative_to(folder.resolve())


def _escape_finding(folder: Path, path: Path) -> Finding:
    rel = path.relative_to(folder).as_posix()
    return Finding(
        rel,
        "outside_folder",
        float("nan"),
        "",
        "error",
        f"a link to {path.resolve()}, outside the campaign folder: not read (copy the file "
        "into the campaign so that its hash and its content are the campaign's)",
    )


def _window_findings(passage, rel: str, streams: list[Stream]) -> list[Finding]:
    """Does the record cover the passage window [start, end)?"""
    if passage.start is None or not streams:
        return []
    start, end = datetime_ns(passage.start), datetime_ns(passage.end)
    t0, t1 = streams[0].t_ns[0], streams[0].t_ns[-1]
    if t0 <= start and t1 >= end - round(1e9 / streams[0].fs_hz):
        return []
    lost = (max(0, t0 - start) + max(0, end - t1)) / 1e9
    return [
        Finding(
            rel,
            "window_coverage",
            lost,
            "s",
            "warning",
            f"passage {passage.id}'s window [{passage.start.isoformat()}, "
            f"{passage.end.isoformat()}) is not all in the record: {lost:.3f} s missing",
        )
    ]


def mark_non_finite(stream: Stream) -> Finding | None:
    """Samples a reader passed as ``ok`` whose value is NaN or infinite (a FLOAT32 miniSEED
    record, a plugin's reader): status ``not_finite``, value NaN, raw 0, and an error finding
    naming the sensor, the file and the first such sample's UTC time."""
    bad = (stream.status == "ok") & ~np.isfinite(np.asarray(stream.value, dtype=float))
    n = int(np.count_nonzero(bad))
    if not n:
        return None
    stream.status = np.where(bad, "not_finite", stream.status).astype(object)
    stream.value = np.where(bad, np.nan, stream.value)
    stream.raw = np.where(bad, 0, stream.raw).astype(np.int64)
    first = np.datetime64(int(stream.t_ns[np.flatnonzero(bad)[0]]), "ns")
    return Finding(
        stream.stream_id,
        "not_finite",
        float(n),
        "samples",
        "error",
        f"{stream.source}: sensor {stream.sensor_id}: {n} of {len(stream)} samples are NaN or "
        f"infinite, the first at {first} UTC (stored with status not_finite and no value)",
    )


def _merge_duplicates(streams: list[Stream]) -> tuple[list[Stream], list[Finding]]:
    """One stream per accelerometer id across files: samples at the same time must be
    identical (merged), a difference is an error."""
    out: list[Stream] = []
    findings: list[Finding] = []
    by_id: dict[str, list[Stream]] = {}
    for s in streams:
        if s.kind == "accel":
            by_id.setdefault(s.stream_id, []).append(s)
        else:
            out.append(s)
    for sid, group in by_id.items():
        if len(group) == 1:
            out.append(group[0])
            continue
        if len({s.fs_hz for s in group}) > 1:
            raise IngestError(f"{sid}: recorded in {[s.source for s in group]} at different rates")
        t = np.concatenate([s.t_ns for s in group])
        order = np.argsort(t, kind="stable")
        t = t[order]
        raw = np.concatenate([s.raw for s in group])[order]
        value = np.concatenate([s.value for s in group])[order]
        status = np.concatenate([s.status for s in group])[order]
        half = 0.5e9 / group[0].fs_hz
        same = np.flatnonzero(np.diff(t) <= half)
        if np.any(raw[same] != raw[same + 1]):
            k = same[np.flatnonzero(raw[same] != raw[same + 1])[0]]
            raise IngestError(
                f"{sid}: {[s.source for s in group]} disagree at "
                f"{np.datetime64(int(t[k]), 'ns')} (conflicting overlap across files)"
            )
        keep = np.ones(len(t), bool)
        keep[same + 1] = False
        base = group[0]
        merged = Stream(
            sid,
            base.sensor_id,
            "accel",
            t[keep],
            raw[keep],
            value[keep],
            status[keep].astype(object),
            base.unit,
            base.fs_hz,
            " + ".join(s.source for s in group),
            dict(base.meta),
        )
        out.append(merged)
        findings.append(
            Finding(
                sid,
                "overlap",
                float(len(same)),
                "samples",
                "info",
                f"{len(same)} samples recorded in {len(group)} files were identical and merged",
            )
        )
    return out, findings


def read_campaign(folder: str | Path, progress=None) -> Campaign:
    """Read and check every file of a campaign folder.

    Parameters
    ----------
    folder : path
        The campaign folder (read only).
    progress : callable, optional
        ``progress(path)`` after each file.

    Raises
    ------
    schemas.campaign.ManifestError
        When ``campaign.toml`` or the folder's layout is wrong (every problem at once).
    IngestError
        When a file cannot be read as its format, or sensors and data do not match.
    """
    folder = Path(folder)
    manifest = load_manifest(folder)
    lasers = {x.channel: (x.id, float(x.range_mm)) for x in manifest.lasers}
    streams: list[Stream] = []
    findings: list[Finding] = []
    files: list[FileInfo] = []

    def take(rel: str, reader: Reader, result: ReadResult) -> None:
        streams.extend(result.streams)
        findings.extend(result.findings)
        findings.extend(f for s in result.streams if (f := mark_non_finite(s)) is not None)
        path = folder / rel
        files.append(
            FileInfo(rel, sha256_file(path), reader.name, sum(len(s) for s in result.streams))
        )
        for extra in reader.companions(path):
            # a sidecar shapes the data (rate, start time, counter): it is part of the input
            files.append(
                FileInfo(
                    extra.relative_to(folder).as_posix(),
                    sha256_file(extra),
                    f"{reader.name}_sidecar",
                    0,
                )
            )
        if progress is not None:
            progress(rel)

    seen_laser_files = set()
    for p in manifest.passages:
        for rel in p.laser_files:
            if rel in seen_laser_files:
                raise IngestError(f"{rel}: named by more than one passage")
            seen_laser_files.add(rel)
            path = folder / rel
            if path.stat().st_size == 0:
                raise IngestError(f"{rel}: the file is empty (passage {p.id})")
            reader = reader_for(path, "laser")
            ctx = ReadContext(rel, lasers=lasers, timezone=manifest.campaign.timezone)
            result = reader.read(path, ctx)
            for s in result.streams:
                s.meta["passage"] = p.id
            result.findings.extend(_window_findings(p, rel, result.streams))
            take(rel, reader, result)
    sensors = {
        a.nslc: (a.id, a.sensitivity_counts_per_ms2) for a in manifest.accelerometers if a.nslc
    }
    accel_dir = folder / "accel"
    accel_files = (
        sorted(p for p in accel_dir.rglob("*") if p.is_file()) if accel_dir.is_dir() else []
    )
    escaped = [p for p in accel_files if not _inside(folder, p)]
    findings.extend(_escape_finding(folder, p) for p in escaped)
    accel_files = [p for p in accel_files if p not in escaped]
    by_file: dict[str, dict[int, tuple[str, float]]] = {}
    for a in manifest.accelerometers:
        if a.file is not None:
            by_file.setdefault(Path(a.file).as_posix(), {})[a.channel or 0] = (
                a.id,
                a.sensitivity_counts_per_ms2,
            )
    for path in accel_files:
        rel = path.relative_to(folder).as_posix()
        reader = reader_for(path, "accel", by_channel=rel in by_file)
        ctx = ReadContext(rel, sensors=sensors, channels=by_file.get(rel, {}))
        take(rel, reader, reader.read(path, ctx))
    streams, dup_findings = _merge_duplicates(streams)
    findings.extend(dup_findings)
    named = {Path(a.file).as_posix() for a in manifest.accelerometers if a.file is not None}
    absent = sorted(named - {p.relative_to(folder).as_posix() for p in accel_files})
    if absent:
        raise IngestError(
            f"campaign.toml: accelerometers name file(s) {absent} that are not in accel/"
        )
    have = {s.sensor_id for s in streams}
    missing = [a.id for a in manifest.accelerometers if a.id not in have]
    if missing:
        raise IngestError(
            f"campaign.toml: accelerometers {missing} have no data in accel/ "
            "(no stream with their nslc)"
        )
    if manifest.passages:
        silent = [x.id for x in manifest.lasers if x.id not in have]
        if silent:
            raise IngestError(f"campaign.toml: lasers {silent} have no data in any laser file")
    files.append(FileInfo("campaign.toml", sha256_file(folder / "campaign.toml"), "manifest", 0))
    findings.extend(rate_findings(streams, "accel"))
    findings.extend(chain_offsets(streams))
    return Campaign(folder, manifest, streams, findings, files)
