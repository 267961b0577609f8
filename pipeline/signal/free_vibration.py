"""The first mode's frequency from a passage's free vibration, without a bridge model.

After the train has left, the deck rings at its first bending frequency.  On a lightly damped
bridge that ringing lasts seconds, and a model's misfit is then multimodal in EI: one percent
of f1 over a hundred periods turns the phase by a period.  A damped sine fitted to the tail
gives f1 to a few 1e-4 (no train, no bridge model), which places a search in the right basin
(:func:`pipeline.calibration.fit.calibrate` starts one of its local searches from the EI that
matches it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from pipeline.signal.passage import PassageRecord

#: A tail shorter than this (s) gives no estimate.
MIN_TAIL_S = 1.0
#: The ringing must stand this many laser-noise deviations above the noise.
MIN_AMPLITUDE_SIGMA = 5.0


@dataclass(frozen=True)
class FreeVibration:
    """A damped sine fitted to a record's tail: frequency (Hz), damping ratio, amplitude (m),
    the frequency's standard deviation (Hz), and where the tail starts (s)."""

    f_Hz: float
    zeta: float
    amplitude_m: float
    f_std_Hz: float
    t_from_s: float


def free_vibration(
    record: PassageRecord, t_from_s: float, f_guess_Hz: float
) -> FreeVibration | None:
    """The damped sine (plus a constant) that fits the record after ``t_from_s``.

    Parameters
    ----------
    record : PassageRecord
        The passage.
    t_from_s : float
        Start of the tail (s on the record's axis): after the last axle has left the span.
    f_guess_Hz : float
        Starting frequency (a model's f1).

    Returns
    -------
    FreeVibration or None
        ``None`` when the tail is shorter than :data:`MIN_TAIL_S`, its ringing is within
        :data:`MIN_AMPLITUDE_SIGMA` of the noise, or the fit does not converge near the guess.
    """
    sel = (record.t_s > t_from_s) & np.isfinite(record.w_m)
    if not sel.any() or record.t_s[sel][-1] - t_from_s < MIN_TAIL_S:
        return None
    tt, y = record.t_s[sel] - t_from_s, record.w_m[sel]
    # the spectrum's peak near the guess starts the fit
    spectrum = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(len(y)), 8 * len(y)))
    freqs = np.fft.rfftfreq(8 * len(y), 1.0 / record.fs_hz)
    band = (freqs > 0.7 * f_guess_Hz) & (freqs < 1.3 * f_guess_Hz)
    if not band.any():
        return None
    f0 = float(freqs[band][np.argmax(spectrum[band])])

    def resid(p: np.ndarray) -> np.ndarray:
        a, b, z, f, c = p
        wn = 2 * np.pi * f
        wd = wn * np.sqrt(max(1 - z * z, 1e-12))
        return np.exp(-z * wn * tt) * (a * np.cos(wd * tt) + b * np.sin(wd * tt)) + c - y

    amp0 = float(np.std(y)) * np.sqrt(2)
    fit = scipy.optimize.least_squares(
        resid,
        [amp0, 0.0, 0.01, f0, 0.0],
        bounds=(
            [-np.inf, -np.inf, 0.0, 0.7 * f_guess_Hz, -np.inf],
            [np.inf, np.inf, 0.5, 1.3 * f_guess_Hz, np.inf],
        ),
        x_scale="jac",
    )
    a, b, z, f, _ = fit.x
    amplitude = float(np.hypot(a, b))
    if amplitude < MIN_AMPLITUDE_SIGMA * record.noise_std_m:
        return None
    s2 = float(fit.fun @ fit.fun) / max(len(y) - 5, 1)
    try:
        f_std = float(np.sqrt(np.linalg.inv(fit.jac.T @ fit.jac)[3, 3] * s2))
    except np.linalg.LinAlgError:
        return None
    return FreeVibration(
        f_Hz=float(f), zeta=float(z), amplitude_m=amplitude, f_std_Hz=f_std, t_from_s=t_from_s
    )
