"""Ambient vibration of a deck with known modes, sampled by two GPS-timed chains.

Each mode's coordinate is a damped oscillator driven by white noise, integrated exactly on a
fine grid (its discrete-time form is exact for a piecewise-constant force); the sensors read the
modal accelerations times the mode shapes plus sensor noise.  Chain 2 samples the same motion a
known offset later, so the offset is in the data, not only in the headers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal


@dataclass(frozen=True)
class Mode:
    """A mode of the deck: kind, order along the span, frequency (Hz), damping ratio."""

    kind: str
    order: int
    f_Hz: float
    zeta: float

    def shape(self, x_m: np.ndarray, y_m: np.ndarray, span_m: float) -> np.ndarray:
        """Bending: ``sin(n pi x / L)`` on both rows; torsion: the same with the sign of y."""
        s = np.sin(self.order * np.pi * np.asarray(x_m) / span_m)
        return s * np.sign(y_m) if self.kind == "torsion" else s


@dataclass(frozen=True)
class GivenShapeMode(Mode):
    """A mode whose bending shape is given at stations along the span instead of the sine.

    ``x_stations_m`` (m, increasing) and ``w_stations`` (any scale) sample the shape along the
    span; it is interpolated linearly between them (a fine sampling, e.g. a mode of a beam on
    elastic bearings from an eigen-analysis).  Torsion takes the sign of y as in :class:`Mode`.
    """

    x_stations_m: tuple[float, ...] = ()
    w_stations: tuple[float, ...] = ()

    def shape(self, x_m: np.ndarray, y_m: np.ndarray, span_m: float) -> np.ndarray:
        """The given shape at ``x_m`` (``span_m`` unused); the sign of y for torsion."""
        s = np.interp(np.asarray(x_m, float), self.x_stations_m, self.w_stations)
        return s * np.sign(y_m) if self.kind == "torsion" else s


def modal_accelerations(
    modes: list[Mode], fs_fine: float, n: int, rng: np.random.Generator, amplitude: float = 1e-3
) -> np.ndarray:
    """``(n_modes, n)`` modal accelerations (m/s^2) on a fine grid.

    Each mode: ``q'' + 2 zeta w q' + w^2 q = a(t)``, ``a`` white and held over each fine step;
    the state is advanced with the exact zero-order-hold discretization, and the acceleration
    is read from the equation of motion.  ``amplitude`` is the RMS of the response accelerations.
    """
    dt = 1.0 / fs_fine
    out = np.empty((len(modes), n))
    for i, m in enumerate(modes):
        w = 2 * np.pi * m.f_Hz
        a = np.array([[0.0, 1.0], [-(w**2), -2 * m.zeta * w]])
        big = np.zeros((3, 3))
        big[:2, :2] = a * dt
        big[1, 2] = dt
        ex = scipy.linalg.expm(big)
        phi, gam = ex[:2, :2], ex[:2, 2]
        force = rng.standard_normal(n)
        # x_{k+1} = phi x_k + gam f_k as IIR filters (one per state component)
        states = []
        for row in (0, 1):
            c = np.zeros((1, 2))
            c[0, row] = 1.0
            b, den = scipy.signal.ss2tf(phi, gam[:, None], c, np.zeros((1, 1)))
            states.append(scipy.signal.lfilter(b[0], den, force))
        acc = force - 2 * m.zeta * w * states[1] - w**2 * states[0]
        out[i] = acc * amplitude / acc.std()
    return out


def chain_records(
    modes: list[Mode],
    x_m: np.ndarray,
    y_m: np.ndarray,
    span_m: float,
    *,
    fs_hz: float,
    n: int,
    offset_s: float,
    chain_of: np.ndarray,
    noise_ms2: float,
    rng: np.random.Generator,
    oversample: int = 10,
) -> np.ndarray:
    """``(n_sensors, n)`` accelerations (m/s^2) at each sensor's chain's sample times.

    Chain 0 samples at ``k / fs``, chain 1 at ``k / fs + offset_s``; the offset must be a whole
    number of fine steps (``1 / (oversample fs)``).
    """
    fs_fine = fs_hz * oversample
    shift = offset_s * fs_fine
    if abs(shift - round(shift)) > 1e-9:
        raise ValueError(f"offset_s = {offset_s} s is not a multiple of 1 / {fs_fine:g} s")
    shift = round(shift)
    q = modal_accelerations(modes, fs_fine, n * oversample + shift + 1, rng)
    shapes = np.array([m.shape(x_m, y_m, span_m) for m in modes])  # (n_modes, n_sensors)
    out = np.empty((len(x_m), n))
    for c in (0, 1):
        idx = np.arange(n) * oversample + (shift if c == 1 else 0)
        rows = np.flatnonzero(chain_of == c)
        out[rows] = shapes[:, rows].T @ q[:, idx]
    return out + noise_ms2 * rng.standard_normal(out.shape)


#: Modes of the test deck: the seed paper's bridge (f1 = 8.61 Hz) with torsion close to it.
DECK_MODES = (
    Mode("bending", 1, 8.61, 0.012),
    Mode("torsion", 1, 9.0, 0.015),
    Mode("torsion", 2, 21.0, 0.015),
    Mode("bending", 2, 34.44, 0.012),
)


def two_rows(span_m: float = 19.85, per_row: int = 7, half_width_m: float = 2.0):
    """Positions of two rows of equally spaced sensors, one chain per row: ``(x, y, chain)``."""
    x = np.tile(np.linspace(0.0, span_m, per_row), 2)
    y = np.repeat([-half_width_m, half_width_m], per_row)
    return x, y, np.repeat([0, 1], per_row)
