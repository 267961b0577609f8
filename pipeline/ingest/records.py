"""What every reader returns: streams of samples and QA findings.

Sample ``n`` of a stream that starts at ``t0`` with rate ``fs`` is at
``t0_ns + round(n * 1e9 / fs)`` (docs/formats.md); readers whose samples are not evenly spaced
(counter gaps) give each sample's time explicitly.
"""

from __future__ import annotations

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
