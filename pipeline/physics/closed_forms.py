"""Closed forms for pinned-pinned beams under moving loads (verification references).

References
----------
.. [1] L. Fryba, *Vibration of Solids and Structures under Moving Loads*, 3rd ed., Thomas
   Telford, 1999, ch. 1 (a constant force crossing a simply supported beam).
.. [2] R. W. Clough and J. Penzien, *Dynamics of Structures*, 2nd ed., 1993, ch. 3 (harmonic
   response of a damped oscillator).
.. [3] docs/physics.md, "Checks against closed forms" (two beams on a Winkler layer;
   cancellation and resonance).
"""

from __future__ import annotations

import numpy as np


def beam_frequency_hz(
    n: int | np.ndarray, span_m: float, EI_Nm2: float, mass_kg_m: float
) -> np.ndarray:
    """``f_n = n^2 pi / (2 L^2) sqrt(EI / m)`` (Hz), the paper's Eq. 16."""
    n = np.asarray(n, dtype=float)
    return n**2 * np.pi / (2 * span_m**2) * np.sqrt(EI_Nm2 / mass_kg_m)


def static_deflection(
    x_m: np.ndarray, a_m: float, P_N: float, span_m: float, EI_Nm2: float
) -> np.ndarray:
    """Static deflection (m, positive down) at ``x`` under a force ``P`` at ``a`` (pinned-pinned).

    ``P b x (L^2 - b^2 - x^2) / (6 L EI)`` for ``x <= a``, ``b = L - a``, and its mirror image.
    """
    x = np.asarray(x_m, dtype=float)
    L, a = span_m, a_m
    b = L - a
    left = P_N * b * x * (L**2 - b**2 - x**2) / (6 * L * EI_Nm2)
    xr = L - x
    right = P_N * a * xr * (L**2 - a**2 - xr**2) / (6 * L * EI_Nm2)
    return np.where(x <= a, left, right)


def _oscillator(
    t: np.ndarray, omega: float, zeta: float, force: float, p: float, t_end: float
) -> np.ndarray:
    """``q'' + 2 zeta w q' + w^2 q = force sin(p t)`` on ``[0, t_end]``, free after; rest at 0."""
    if not 0 <= zeta < 1:
        raise ValueError(f"zeta must be in [0, 1) (underdamped), got {zeta!r}")
    wd = omega * np.sqrt(1 - zeta**2)
    den = (omega**2 - p**2) ** 2 + (2 * zeta * omega * p) ** 2

    def forced(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if zeta == 0 and abs(omega - p) < 1e-12 * omega:
            q = force / (2 * omega**2) * (np.sin(omega * tt) - omega * tt * np.cos(omega * tt))
            dq = force / 2 * tt * np.sin(omega * tt)
            return q, dq
        x = force / np.sqrt(den)
        phase = np.arctan2(2 * zeta * omega * p, omega**2 - p**2)
        a = x * np.sin(phase)
        b = (zeta * omega * a - x * p * np.cos(phase)) / wd
        env = np.exp(-zeta * omega * tt)
        q = x * np.sin(p * tt - phase) + env * (a * np.cos(wd * tt) + b * np.sin(wd * tt))
        dq = x * p * np.cos(p * tt - phase) + env * (
            (-zeta * omega * a + wd * b) * np.cos(wd * tt)
            + (-zeta * omega * b - wd * a) * np.sin(wd * tt)
        )
        return q, dq

    q, _ = forced(np.minimum(t, t_end))
    after = t > t_end
    if np.any(after):
        q1, dq1 = forced(np.array([t_end]))
        s = t[after] - t_end
        env = np.exp(-zeta * omega * s)
        q[after] = env * (
            q1[0] * np.cos(wd * s) + (dq1[0] + zeta * omega * q1[0]) / wd * np.sin(wd * s)
        )
    return np.where(t < 0, 0.0, q)


def moving_force_response(
    t_s: np.ndarray,
    x_m: float,
    *,
    P_N: float,
    speed_m_s: float,
    span_m: float,
    EI_Nm2: float,
    mass_kg_m: float,
    zeta: float | np.ndarray = 0.0,
    n_modes: int = 25,
) -> np.ndarray:
    """Deflection (m, positive down) at ``x`` of a constant force crossing a pinned beam.

    Modal form of Fryba [1]: ``q_n'' + 2 zeta_n w_n q_n' + w_n^2 q_n = 2P/(mL) sin(n pi v t / L)``
    while the force is on the span, free vibration after; ``w = sum q_n sin(n pi x / L)``.

    Parameters
    ----------
    zeta : float or array
        Modal damping ratio, one for all modes or one per mode.
    n_modes : int
        Number of modes summed.
    """
    t = np.asarray(t_s, dtype=float)
    zetas = np.broadcast_to(np.asarray(zeta, dtype=float), (n_modes,))
    t_end = span_m / speed_m_s
    w = np.zeros_like(t)
    for n in range(1, n_modes + 1):
        omega = (n * np.pi / span_m) ** 2 * np.sqrt(EI_Nm2 / mass_kg_m)
        p = n * np.pi * speed_m_s / span_m
        q = _oscillator(t, omega, float(zetas[n - 1]), 2 * P_N / (mass_kg_m * span_m), p, t_end)
        w += q * np.sin(n * np.pi * x_m / span_m)
    return w


def free_vibration_amplitude_mode1(
    alpha_F: float, P_N: float, span_m: float, EI_Nm2: float
) -> float:
    """Mode-1 free amplitude (m) after one force crossed an undamped beam [3]:
    ``2 delta1 alpha / (1 - alpha^2) |cos(pi / (2 alpha))|``, ``delta1 = 2 P L^3 / (pi^4 EI)``."""
    delta1 = 2 * P_N * span_m**3 / (np.pi**4 * EI_Nm2)
    if abs(alpha_F - 1.0) < 1e-9:  # 0/0: the limit of alpha cos(pi / 2 alpha) / (1 - alpha^2)
        return float(np.pi * delta1 / 2)
    return float(abs(2 * delta1 * alpha_F / (1 - alpha_F**2) * np.cos(np.pi / (2 * alpha_F))))


def cancellation_speeds(f1_hz: float, span_m: float, k: np.ndarray | int) -> np.ndarray:
    """Speeds (m/s) at which one force leaves no mode-1 free vibration: ``2 f1 L / (2k - 1)``."""
    return 2 * f1_hz * span_m / (2 * np.asarray(k, dtype=float) - 1)


def resonance_speeds(f1_hz: float, spacing_m: float, i: np.ndarray | int) -> np.ndarray:
    """Speeds (m/s) at which forces spaced ``d`` excite mode 1 in resonance: ``f1 d / i``."""
    return f1_hz * spacing_m / np.asarray(i, dtype=float)


def two_beam_frequencies_hz(
    kappa: float, m_r: float, EI_r: float, m_b: float, EI_b: float, k_f: float
) -> tuple[float, float]:
    """In-phase and out-of-phase frequencies (Hz) of two pinned beams on a Winkler layer, for
    the mode with wavenumber ``kappa = (n pi / L)^4`` (or its FD value) [3]."""
    a_r = EI_r * kappa + k_f
    a_b = EI_b * kappa + k_f
    s = a_r / m_r + a_b / m_b
    d = np.sqrt((a_r / m_r - a_b / m_b) ** 2 + 4 * k_f**2 / (m_r * m_b))
    return float(np.sqrt(0.5 * (s - d)) / (2 * np.pi)), float(np.sqrt(0.5 * (s + d)) / (2 * np.pi))


def two_beam_roots(
    kappa: float,
    m_r: float,
    EI_r: float,
    m_b: float,
    EI_b: float,
    k_f: float,
    c_f: float,
    c_b: float = 0.0,
) -> np.ndarray:
    """The four roots s (1/s) of one mode of the damped two-beam system [3] (per length)."""
    coeffs = [
        m_r * m_b,
        c_f * (m_r + m_b) + c_b * m_r,
        m_r * (EI_b * kappa + k_f) + m_b * (EI_r * kappa + k_f) + c_b * c_f,
        c_f * (EI_r + EI_b) * kappa + c_b * (EI_r * kappa + k_f),
        EI_r * EI_b * kappa**2 + k_f * (EI_r + EI_b) * kappa,
    ]
    return np.roots(coeffs)
