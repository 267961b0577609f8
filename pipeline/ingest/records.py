"""What every reader returns: streams of samples and QA findings.

Sample ``n`` of a stream that starts at ``t0`` with rate ``fs`` is at
``t0_ns + round(n * 1e9 / fs)`` (docs/formats.md); readers whose samples are not evenly spaced
(counter gaps) give each sample's time explicitly.
"""

from __future__ import annotations

import errno
import os
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Severity = Literal["info", "warning", "error"]


class IngestError(ValueError):
    """A file that cannot be read as its format; the message names the file and the byte
    offset, line or key."""


@dataclass(frozen=True)
class Finding:
    """One QA result: which stream, which check, the measured value and what it means."""

    stream: str
    check: str
    value: float
    unit: str
    severity: Severity
    message: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (``ballast ingest --json``: ``qa`` entries)."""
        return {
            "stream": self.stream,
            "check": self.check,
            "value": self.value,
            "unit": self.unit,
            "severity": self.severity,
            "message": self.message,
        }


def read_file_bytes(path, rel: str) -> bytes:
    """A file's bytes; an unreadable or empty file is an :class:`IngestError` naming it."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None
    if not data:
        raise IngestError(f"{rel}: the file is empty")
    return data


def first_offset(path, rel: str, needle: bytes, chunk: int = 1 << 22) -> int:
    """Byte offset of the first ``needle`` in a file, read in chunks (4 MiB of memory
    whatever the file's size), a sparse file's holes skipped; -1 when it is not there.

    A reader calls it before it reads a whole file, so a file that cannot be its format (a
    2 GiB sparse file, zeros from some byte on) is refused in bounded memory.

    Raises
    ------
    IngestError
        The file cannot be read.
    """
    try:
        with path.open("rb", buffering=0) as f:
            return _scan(f, needle, chunk)
    except OSError as exc:
        raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None


def _scan(f, needle: bytes, chunk: int) -> int:
    """:func:`first_offset` on an open file."""
    pos, tail = 0, b""
    while True:
        start = _next_data(f, pos, needle)
        if start < 0:
            return -1
        if start != pos:  # a hole between: zeros, which no needle without a NUL spans
            pos, tail = start, b""
        f.seek(pos)
        block = f.read(chunk)
        if not block:
            return -1
        buf = tail + block
        at = buf.find(needle)
        if at >= 0:
            return pos - len(tail) + at
        tail = buf[-(len(needle) - 1) :] if len(needle) > 1 else b""
        pos += len(block)


def _next_data(f, pos: int, needle: bytes) -> int:
    """``pos``, or where data starts again after a hole at ``pos`` (holes read as zeros, so
    they hold no needle without a NUL); -1 when only a hole is left."""
    if b"\0" in needle or not hasattr(os, "SEEK_DATA"):
        return pos
    try:
        return os.lseek(f.fileno(), pos, os.SEEK_DATA)
    except OSError as exc:
        return -1 if exc.errno == errno.ENXIO else pos


def first_hole(path, rel: str, min_len: int) -> tuple[int, int] | None:
    """The first hole of a sparse file at least ``min_len`` bytes long, as ``(start, end)``
    byte offsets (``end`` the file's size for a hole to the end); None when there is none, or
    the file system does not say (no ``SEEK_HOLE``). Found from the file's extents
    (``lseek``), nothing read.

    Raises
    ------
    IngestError
        The file cannot be opened.
    """
    if not hasattr(os, "SEEK_HOLE"):
        return None
    try:
        with path.open("rb", buffering=0) as f:
            return _hole_from(f.fileno(), os.fstat(f.fileno()).st_size, min_len)
    except OSError as exc:
        raise IngestError(f"{rel}: cannot read: {exc.strerror}") from None


def _hole_from(fd: int, size: int, min_len: int) -> tuple[int, int] | None:
    """:func:`first_hole` on an open file of ``size`` bytes."""
    pos = 0
    while pos < size:
        try:
            start = os.lseek(fd, pos, os.SEEK_HOLE)
        except OSError:
            return None
        if start >= size:  # the virtual hole at the end of every file
            return None
        try:
            end = os.lseek(fd, start, os.SEEK_DATA)
        except OSError as exc:
            if exc.errno != errno.ENXIO:
                return None
            end = size
        if end - start >= min_len:
            return start, end
        pos = end
    return None


def datetime_ns(dt) -> int:
    """UTC ns of an aware datetime, in integer arithmetic (floats lose the microseconds)."""
    import calendar

    utc = dt.utctimetuple()
    return (calendar.timegm(utc) * 1_000_000 + dt.microsecond) * 1000


def sample_times_ns(t0_ns: int, fs_hz: float, n: int | np.ndarray) -> np.ndarray:
    """``t0_ns + round(k * 1e9 / fs)`` for ``k = 0 .. n - 1`` (or for the given indices)."""
    k = np.arange(n, dtype=np.int64) if np.isscalar(n) else np.asarray(n, dtype=np.int64)
    step = 1e9 / fs_hz
    # exact integer arithmetic where the step is a whole number of ns (1 kHz, 200 Hz)
    if float(step).is_integer():
        return t0_ns + k * int(step)
    return t0_ns + np.rint(k * step).astype(np.int64)


@dataclass
class Stream:
    """A stream of samples from one sensor.

    Attributes
    ----------
    stream_id : str
        Where it came from (a NSLC id, or ``file#S1``).
    sensor_id : str
        The manifest's sensor id.
    kind : {"accel", "laser"}
        Table it belongs to.
    t_ns : numpy.ndarray
        int64 UTC nanoseconds of every sample.
    raw : numpy.ndarray
        int64 counts or codes as recorded.
    value : numpy.ndarray
        float64 in SI (m/s^2 for accelerometers, m for laser distance d).
    status : numpy.ndarray
        ``"ok"`` or a code per sample.
    unit : str
        SI unit of ``value``.
    fs_hz : float
        Nominal or measured rate.
    source : str
        File path relative to the campaign folder.
    meta : dict
        Calibration and header values worth keeping (sensitivity, range, timing quality).
    """

    stream_id: str
    sensor_id: str
    kind: Literal["accel", "laser"]
    t_ns: np.ndarray
    raw: np.ndarray
    value: np.ndarray
    status: np.ndarray
    unit: str
    fs_hz: float
    source: str
    meta: dict[str, object] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def t0_ns(self) -> int:
        """Time of the first sample (UTC ns)."""
        return int(self.t_ns[0])


@dataclass
class ReadResult:
    """A reader's output for one file: its streams and its findings."""

    streams: list[Stream]
    findings: list[Finding]
