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
from pipeline.signal.noise import P_MAX_QUIET, ARNoise, SpectralNoise, noise_model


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
    """Prewhitening by the noise's own AR(p) model (:class:`pipeline.signal.noise.ARNoise`:
    Burg, the order by AIC), so a white-noise score test applies to the whitened residual.

    ``whiten(x)`` filters along the first axis of an ``(n,)`` or ``(n, k)`` array and returns
    ``n - p`` rows; ``sigma_m`` is the innovations' standard deviation (m).  Built from the
    quiet record alone (:meth:`from_quiet`, about a second: blind to a wander slower than about
    1 Hz) or from a calibrated model's residual over the whole record (:meth:`from_record`:
    the noise under the null hypothesis that the model is complete, ten times the samples).
    docs/diagnosis.md, "The noise model".
    """

    noise: ARNoise | SpectralNoise

    @property
    def sigma_m(self) -> float:
        """Standard deviation of the whitened noise (m)."""
        return self.noise.sigma_m

    @property
    def order(self) -> int:
        """The AR order ``p``."""
        return self.noise.order

    @property
    def rho(self) -> float:
        """The lag-one coefficient of the whitening (``e_t = x_t - rho x_{t-1} - ...``)."""
        if isinstance(self.noise, ARNoise):
            return -self.noise.a[1] if self.noise.order else 0.0
        e = self.noise.whiten(np.eye(3)[:, :1])
        return float(-e[1, 0] / e[0, 0]) if e.shape[0] > 1 else 0.0

    @classmethod
    def from_quiet(cls, quiet_m: np.ndarray, p_max: int = P_MAX_QUIET) -> Whitener:
        """Fit to the quiet record (the noise alone); the order by AIC up to ``p_max``."""
        return cls(ARNoise.fit(quiet_m, p_max=p_max, source="quiet"))

    @classmethod
    def from_record(cls, quiet_m: np.ndarray, residual_m: np.ndarray | None) -> Whitener:
        """Fit to a calibrated model's residual over the whole record (noise plus what the
        model misses; the noise itself under the null hypothesis of a test): white noise plus
        slow relaxation components by Whittle's likelihood
        (:class:`pipeline.signal.noise.SpectralNoise`); from the quiet record alone when there
        is no residual or it is no longer than the quiet record."""
        return cls(noise_model(quiet_m, residual_m))

    @classmethod
    def ar1(cls, quiet_m: np.ndarray) -> Whitener:
        """The former whitening: an AR(1) fitted to the quiet record by its lag-one
        correlation (kept for comparison; docs/diagnosis.md, "The noise model")."""
        q = np.asarray(quiet_m, float)
        q = q[np.isfinite(q)] - np.nanmean(q)
        rho = float(np.clip(q[1:] @ q[:-1] / (q @ q), -0.99, 0.99)) if q.size > 2 else 0.0
        e = q[1:] - rho * q[:-1]
        return cls(ARNoise((1.0, -rho), float(np.std(e, ddof=1)), q.size, "fixed", "quiet"))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Whiten along the first axis (NaN samples become 0), ``n - p`` rows."""
        return self.noise.whiten(x)
