"""An independent modal moving-mass reference for the time-varying path (issue 13).

Written from scratch in numpy: it calls no solver of :mod:`pipeline.physics`.  A pinned
Euler-Bernoulli beam (span ``L``, mass ``m`` per length, stiffness ``EI``; the bare bridge, or
bridge and rail rigidly bonded as the model's structure is without ``ballast_coupling``) in its
exact modes ``phi_n(x) = sin(n pi x / L)``, ``n = 1 .. n_modes``, with modal mass ``m L / 2``,
stiffness ``EI (n pi / L)^4 L / 2`` and Rayleigh damping ``a M + b K`` of ratio ``zeta`` at the
beam's exact modes 1 and 3.  Each load point ``j`` at ``x_j = v t - d_j`` carries

* its weight ``P_j`` (downward);
* an unsprung mass ``m_j = mass_fraction P_j / g`` in contact with the beam, whose inertia
  follows the contact point: ``m_j d^2/dt^2 w(x_j(t), t) = m_j (w_tt + 2 v w_xt + v^2 w_xx)``
  (Fryba, *Vibration of Solids and Structures under Moving Loads*, 1999, ch. 4);
* a sprung body ``M_j = sprung_fraction P_j / g`` on a spring ``k_j = M_j (2 pi f_b)^2`` and a
  dashpot ``c_j = 2 zeta_b M_j (2 pi f_b)`` to the contact point (a quarter-car; Yang, Yau and
  Wu, *Vehicle-Bridge Interaction Dynamics*, 2004, ch. 2).  Its weight is part of ``P_j`` and
  carried by the spring's preload, so the dynamic equation of the body has no gravity.  Off
  the span the contact point is the rigid ground (``w = 0``).

The equations in the modal amplitudes ``q`` and the body displacements ``z`` (up):

    (M_b + sum_j m_j phi_j phi_j^T) q'' + C_b q' + K_b q
        = sum_j phi_j [-P_j - m_j (2 v phi_j'^T q' + v^2 phi_j''^T q) + s_j]
    M_j z_j'' = -s_j,   s_j = k_j (z_j - phi_j^T q) + c_j (z_j' - phi_j^T q' - v phi_j'^T q)

with ``phi_j = phi(x_j)`` zero off the span, integrated by the classical fourth-order
Runge-Kutta method at a fixed step (sub-divided so that the highest mode stays well inside
RK4's stability limit).  Its own convergence (modes, step) is checked by
``tests/physics/test_moving_mass_reference.py`` and quoted in docs/physics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Beam:
    """The pinned beam of the reference.

    Parameters
    ----------
    span_m : float
        Span L (m).
    mass_kg_m : float
        Mass per length (kg/m).
    EI_Nm2 : float
        Bending stiffness (N m^2).
    zeta : float
        Rayleigh damping ratio at the beam's exact bending modes 1 and 3 (1).
    """

    span_m: float
    mass_kg_m: float
    EI_Nm2: float
    zeta: float = 0.0

    def wavenumbers(self, n_modes: int) -> np.ndarray:
        """``n pi / L`` (1/m) for ``n = 1 .. n_modes``."""
        return np.pi * np.arange(1, n_modes + 1) / self.span_m

    def omegas(self, n_modes: int) -> np.ndarray:
        """Exact circular frequencies (rad/s) of the first ``n_modes`` bending modes."""
        return self.wavenumbers(n_modes) ** 2 * math.sqrt(self.EI_Nm2 / self.mass_kg_m)


@dataclass(frozen=True)
class Riders:
    """Moving loads and what rides on them.

    Parameters
    ----------
    offsets_m : numpy.ndarray
        Positions behind the train's front (m).
    loads_N : numpy.ndarray
        Weights (N, downward).
    mass_fraction : float
        Unsprung mass in contact with the beam, as a fraction of ``P / g`` (1).
    sprung_fraction : float
        Sprung body mass, as a fraction of ``P / g`` (1).
    body_freq_Hz : float
        The body's natural frequency on its suspension with the contact point held (Hz).
    body_zeta : float
        The suspension's damping ratio (1).
    """

    offsets_m: np.ndarray
    loads_N: np.ndarray
    mass_fraction: float = 0.0
    sprung_fraction: float = 0.0
    body_freq_Hz: float = 1.5
    body_zeta: float = 0.2


def modal_matrices(beam: Beam, n_modes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Diagonal modal mass (kg), damping (N s/m) and stiffness (N/m) of the bare beam.

    Rayleigh ``C = a M + b K`` with ratio ``beam.zeta`` at the exact modes 1 and 3 (Chopra,
    *Dynamics of Structures*, section 11.4).
    """
    half = 0.5 * beam.span_m
    m_n = np.full(n_modes, beam.mass_kg_m * half)
    k_n = beam.EI_Nm2 * beam.wavenumbers(n_modes) ** 4 * half
    w1, w3 = beam.omegas(3)[[0, 2]]
    a = 2 * beam.zeta * w1 * w3 / (w1 + w3)
    b = 2 * beam.zeta / (w1 + w3)
    return m_n, a * m_n + b * k_n, k_n


@dataclass(frozen=True)
class _Setup:
    """Everything the right-hand side needs, formed once."""

    kn: np.ndarray
    m_n: np.ndarray
    c_n: np.ndarray
    k_n: np.ndarray
    offsets: np.ndarray
    loads: np.ndarray
    m_un: np.ndarray
    m_sp: np.ndarray
    k_sp: np.ndarray
    c_sp: np.ndarray
    speed: float
    span: float
    convective: float


def _setup(beam: Beam, riders: Riders, speed_m_s: float, n_modes: int, convective: float):
    m_n, c_n, k_n = modal_matrices(beam, n_modes)
    p = np.asarray(riders.loads_N, float)
    m_sp = riders.sprung_fraction * p / GRAVITY_M_S2
    wb = 2 * math.pi * riders.body_freq_Hz
    return _Setup(
        kn=beam.wavenumbers(n_modes),
        m_n=m_n,
        c_n=c_n,
        k_n=k_n,
        offsets=np.asarray(riders.offsets_m, float),
        loads=p,
        m_un=riders.mass_fraction * p / GRAVITY_M_S2,
        m_sp=m_sp,
        k_sp=m_sp * wb**2,
        c_sp=2 * riders.body_zeta * m_sp * wb,
        speed=float(speed_m_s),
        span=beam.span_m,
        convective=float(convective),
    )


def _rhs(s: _Setup, t: float, y: np.ndarray) -> np.ndarray:
    """``dy/dt`` of the state ``y = [q, q', z, z']`` at time ``t`` (s)."""
    n, nz = len(s.kn), len(s.loads)
    q, qd = y[:n], y[n : 2 * n]
    z, zd = y[2 * n : 2 * n + nz], y[2 * n + nz :]
    x = s.speed * t - s.offsets
    on = (x > 0) & (x < s.span)
    ang = np.outer(x, s.kn)
    phi = np.where(on[:, None], np.sin(ang), 0.0)  # (n_loads, n_modes)
    phi1 = np.where(on[:, None], s.kn * np.cos(ang), 0.0)
    phi2 = -(s.kn**2) * phi
    w_c = phi @ q
    wd_c = phi @ qd + s.speed * (phi1 @ q)
    spring = s.k_sp * (z - w_c) + s.c_sp * (zd - wd_c)  # up on the beam, down on the body
    convect = s.convective * (2 * s.speed * (phi1 @ qd) + s.speed**2 * (phi2 @ q))
    contact = np.where(on, -s.loads - s.m_un * convect + spring, 0.0)
    mass = np.diag(s.m_n) + (phi.T * s.m_un) @ phi
    qdd = np.linalg.solve(mass, phi.T @ contact - s.c_n * qd - s.k_n * q)
    with np.errstate(divide="ignore", invalid="ignore"):
        zdd = np.where(s.m_sp > 0, -spring / s.m_sp, 0.0)
    return np.concatenate([qd, qdd, zd, zdd])


def _rk4_step(s: _Setup, t: float, y: np.ndarray, dt: float) -> np.ndarray:
    k1 = _rhs(s, t, y)
    k2 = _rhs(s, t + 0.5 * dt, y + 0.5 * dt * k1)
    k3 = _rhs(s, t + 0.5 * dt, y + 0.5 * dt * k2)
    k4 = _rhs(s, t + dt, y + dt * k3)
    return y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def simulate(
    beam: Beam,
    riders: Riders,
    speed_m_s: float,
    t_s: np.ndarray,
    x_out_m: np.ndarray,
    *,
    n_modes: int = 20,
    dt_s: float = 1e-4,
    convective: float = 1.0,
) -> np.ndarray:
    """Beam deflection (m, up) at ``x_out_m`` under the moving loads and their riders.

    Parameters
    ----------
    beam : Beam
        The pinned beam.
    riders : Riders
        The loads and what rides on them.
    speed_m_s : float
        Speed (m/s); the front is at ``x = 0`` at ``t = 0``.
    t_s : numpy.ndarray
        Uniform output times (s); the beam and bodies are at rest at the first, which must be
        before any load enters.
    x_out_m : numpy.ndarray
        Output positions (m).
    n_modes : int
        Number of sine modes.
    dt_s : float
        Largest RK4 step (s); each output interval is divided into equal steps no longer than
        this and than ``2 / omega_max`` (RK4 is stable to ``omega dt = 2.78``).
    convective : float
        Factor on the convective terms ``2 v w_xt + v^2 w_xx`` (1; 0 or -1 for diagnosis).

    Returns
    -------
    numpy.ndarray
        ``(len(x_out_m), len(t_s))`` deflections (m).
    """
    t = np.asarray(t_s, float)
    if np.any(speed_m_s * t[0] - np.asarray(riders.offsets_m) > 0):
        raise ValueError("the record must start before the first load enters the span")
    s = _setup(beam, riders, speed_m_s, n_modes, convective)
    dt_out = float(t[1] - t[0])
    dt_max = min(dt_s, 2.0 / beam.omegas(n_modes)[-1])
    sub = max(1, math.ceil(dt_out / dt_max - 1e-9))
    dt = dt_out / sub
    n, nz = n_modes, len(s.loads)
    y = np.zeros(2 * n + 2 * nz)
    hist = np.zeros((len(t), n))
    first_in = (np.min(s.offsets) / speed_m_s) - dt_out
    for k in range(1, len(t)):
        t0 = t[k - 1]
        if t[k] < first_in:
            continue  # nothing on the span yet: the state stays at rest
        for i in range(sub):
            y = _rk4_step(s, t0 + i * dt, y, dt)
        hist[k] = y[:n]
    x_out = np.atleast_1d(np.asarray(x_out_m, float))
    return np.sin(np.outer(x_out, s.kn)) @ hist.T
