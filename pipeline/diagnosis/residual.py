"""The residual seen by window along the passage and by frequency band, and its whitening.

Window and band errors use the paper's Eq. 25 normalisation of the whole record, so they are
comparable with the total error and with the noise floor: ``mean_window |r| / mean_all |w|``.
The noise floor of a band is what white laser noise alone leaves there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.physics.trains import Train


@dataclass(frozen=True)
class Window:
    """A stretch of the record, times from ``base.t_entry_s`` (s); ``error`` as Eq. 25."""

    name: str
    t_start_s: float
    t_end_s: float
    error: float
    noise_floor: float


@dataclass(frozen=True)
class Band:
    """A frequency band of the residual (Hz); ``error`` as Eq. 25."""

    name: str
    f_low_Hz: float
    f_high_Hz: float
    error: float
    noise_floor: float


def _scale(w_m: np.ndarray) -> float:
    return float(np.nanmean(np.abs(w_m)))


def vehicle_windows(
    train: Train, speed_m_s: float, span_m: float, axles: bool = True
) -> list[tuple[str, float, float]]:
    """``(transit_k, start, end)``: from vehicle k's first axle reaching x = 0 to its last
    leaving x = L (s after the train front's entry), k from 1."""
    out = []
    front = 0.0
    for k, v in enumerate(train.vehicles, start=1):
        first = front + min(v.axle_offsets_m)
        last = front + max(v.axle_offsets_m)
        out.append((f"transit_{k}", first / speed_m_s, (last + span_m) / speed_m_s))
        front += v.length_m
    return out


def residual_windows(
    t_rel_s: np.ndarray,
    measured_m: np.ndarray,
    residual_m: np.ndarray,
    noise_std_m: float,
    train: Train,
    speed_m_s: float,
    span_m: float,
) -> list[Window]:
    """Errors in the windows ``before``, ``transit_k`` and ``after`` (docs/diagnosis.md);
    ``t_rel_s`` is the record's time from the entry."""
    scale = _scale(measured_m)
    floor = math.sqrt(2 / math.pi) * noise_std_m / scale
    transit = vehicle_windows(train, speed_m_s, span_m)
    spans = [("before", float(t_rel_s[0]), 0.0), *transit]
    spans.append(("after", transit[-1][2], float(t_rel_s[-1])))
    out = []
    for name, a, b in spans:
        sel = (t_rel_s >= a) & (t_rel_s < b) & np.isfinite(residual_m)
        err = float(np.mean(np.abs(residual_m[sel])) / scale) if sel.any() else float("nan")
        out.append(Window(name, a, b, err, floor))
    return out


def residual_bands(
    residual_m: np.ndarray, fs_hz: float, f1_Hz: float, measured_m: np.ndarray, noise_std_m: float
) -> list[Band]:
    """Errors of the residual in ``quasi_static`` (below 0.5 f1), ``first_mode`` (0.5 to 1.5
    f1) and ``higher`` (above 1.5 f1), by an FFT mask."""
    r = np.where(np.isfinite(residual_m), residual_m, 0.0)
    spec = np.fft.rfft(r)
    f = np.fft.rfftfreq(len(r), 1.0 / fs_hz)
    scale = _scale(measured_m)
    nyquist = fs_hz / 2
    out = []
    for name, lo, hi in (
        ("quasi_static", 0.0, 0.5 * f1_Hz),
        ("first_mode", 0.5 * f1_Hz, 1.5 * f1_Hz),
        ("higher", 1.5 * f1_Hz, nyquist),
    ):
        mask = (f >= lo) & (f < hi) if hi < nyquist else (f >= lo)
        part = np.fft.irfft(np.where(mask, spec, 0.0), n=len(r))
        white = noise_std_m * math.sqrt((min(hi, nyquist) - lo) / nyquist)
        out.append(
            Band(
                name,
                lo,
                hi,
                float(np.mean(np.abs(part)) / scale),
                math.sqrt(2 / math.pi) * white / scale,
            )
        )
    return out


@dataclass(frozen=True)
class Whitener:
    """AR(1) prewhitening ``e_t = x_t - rho x_{t-1}`` fitted to the quiet record: the noise's
    own correlation, so a white-noise score test applies to the whitened residual."""

    rho: float
    sigma_m: float

    @classmethod
    def from_quiet(cls, quiet_m: np.ndarray) -> Whitener:
        """Fit to the quiet record (the noise alone)."""
        q = np.asarray(quiet_m, float)
        q = q[np.isfinite(q)] - np.nanmean(q)
        rho = float(np.clip(q[1:] @ q[:-1] / (q @ q), -0.99, 0.99)) if q.size > 2 else 0.0
        e = q[1:] - rho * q[:-1]
        return cls(rho, float(np.std(e, ddof=1)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Whiten along the first axis (NaN rows become 0 and drop out)."""
        x = np.where(np.isfinite(x), x, 0.0)
        return x[1:] - self.rho * x[:-1]
