"""Time-varying train-bridge interaction: masses and sprung bodies moving with the loads.

With ``train_mass`` or ``vehicle_suspension`` the mass matrix changes as the train moves, so
the exact LTI solver no longer applies.  This path works in the sine basis of the grid
(:mod:`pipeline.physics.sine_basis`): the wavenumbers up to ``f_dyn_Hz`` are integrated, the
rest respond statically to the contact forces (the mode-acceleration method), and each load
point ``j`` at ``x_j = v t - offset_j`` carries

* an unsprung mass ``m_j`` that follows the track: its inertia ``m_j d^2 w(x_j(t), t)/dt^2`` with
  the convective terms ``2 v w' + v^2 w''`` (Fryba, *Vibration of Solids and Structures under
  Moving Loads*, 1999, ch. 4);
* a sprung body ``M_j`` on a spring and a dashpot of natural frequency ``f_b`` and damping ratio
  ``zeta_b`` to the contact point (a quarter-car; Yang, Yau and Wu, *Vehicle-Bridge Interaction
  Dynamics*, 2004, ch. 2).

The coupled equations are integrated with Newmark's average acceleration (unconditionally
stable, second order, no numerical damping; Newmark 1959), with the matrices re-formed at every
step.  The shapes that load and read the grid are the hat-interpolated sine vectors, exactly as
the LTI path loads its nodes; their slope and curvature in the convective terms are those of
the continuous sines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.physics.assembly import System
from pipeline.physics.sine_basis import sine_blocks
from pipeline.physics.trains import Forces

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Riders:
    """What moves with the loads: fractions of each load's weight ``P / g``.

    Parameters
    ----------
    mass_fraction : float
        Unsprung mass moving with the contact point, as a fraction of ``P / g``.
    sprung_fraction : float
        Sprung body mass, as a fraction of ``P / g``.
    body_freq_Hz, body_zeta : float
        The body's natural frequency on its suspension (Hz) and damping ratio.
    """

    mass_fraction: float = 0.0
    sprung_fraction: float = 0.0
    body_freq_Hz: float = 1.5
    body_zeta: float = 0.2

    @property
    def active(self) -> bool:
        """True when anything moves with the loads."""
        return self.mass_fraction > 0 or self.sprung_fraction > 0


class TimeVaryingError(ValueError):
    """The structure cannot take the time-varying path."""


def _hat_shapes(s: np.ndarray, x: np.ndarray, h: float) -> np.ndarray:
    """``(len(x), n_modes)`` sine vectors interpolated by hats at ``x`` (zero off the span)."""
    n_int = s.shape[0]
    padded = np.vstack([np.zeros((1, s.shape[1])), s, np.zeros((1, s.shape[1]))])
    u = x / h
    i = np.floor(u).astype(int)
    frac = u - i
    on = (i >= 0) & (i <= n_int)
    out = np.zeros((len(x), s.shape[1]))
    ii = i[on]
    out[on] = (1 - frac[on])[:, None] * padded[ii] + frac[on][:, None] * padded[ii + 1]
    return out


def simulate_time_varying(
    system: System,
    forces: Forces,
    speed_m_s: float,
    t_rel_s: np.ndarray,
    riders: Riders,
    x_out_m: np.ndarray,
    *,
    f_dyn_Hz: float = 200.0,
) -> np.ndarray:
    """Bridge deflection (m, up) at ``x_out_m`` with masses and bodies moving with the loads.

    Parameters
    ----------
    system : System
        An assembled structure that decouples in the sine basis (no elastic bearings or
        rotational restraint).
    forces : Forces
        The moving loads (N, downward) and their offsets behind the front (m).
    speed_m_s : float
        Train speed (m/s).
    t_rel_s : numpy.ndarray
        Uniform times (s) from the front's entry; the structure is at rest at the first.
    riders : Riders
        What moves with the loads.
    x_out_m : numpy.ndarray
        Output positions along the span (m).
    f_dyn_Hz : float
        Wavenumbers whose lowest frequency is below this are integrated; the rest are static.
    """
    parts = sine_blocks(system)
    if parts is None:
        raise TimeVaryingError(
            "train_mass and vehicle_suspension need a structure that decouples in the sine "
            "basis: they cannot be combined with elastic_bearings or rotational_restraint"
        )
    m_b, c_b, k_b, _ = parts
    n_int, nb, _ = m_b.shape
    grid = system.grid
    h, span = grid.h, grid.span_m
    n_iv = grid.n_intervals
    s = np.sqrt(2.0 / n_iv) * np.sin(
        np.pi * np.outer(np.arange(1, n_iv), np.arange(1, n_iv)) / n_iv
    )
    w2 = np.array(
        [np.linalg.eigvals(np.linalg.solve(m_b[i], k_b[i])).real.min() for i in range(n_int)]
    )
    dyn = np.flatnonzero(np.sqrt(np.maximum(w2, 0)) <= 2 * math.pi * f_dyn_Hz)
    stat = np.setdiff1d(np.arange(n_int), dyn)
    load_beam = nb - 1  # the track when there is a layer, else the bridge
    nd = len(dyn) * nb
    # dynamic coordinates ordered (wavenumber, beam)
    md = np.zeros((nd, nd))
    cd = np.zeros((nd, nd))
    kd = np.zeros((nd, nd))
    for a, i in enumerate(dyn):
        sl = slice(a * nb, (a + 1) * nb)
        md[sl, sl], cd[sl, sl], kd[sl, sl] = m_b[i], c_b[i], k_b[i]
    load_rows = np.arange(len(dyn)) * nb + load_beam
    out_rows = np.arange(len(dyn)) * nb  # the bridge's amplitude

    p = np.asarray(forces.loads_N, float)
    nf = len(p)
    m_un = riders.mass_fraction * p / GRAVITY_M_S2
    m_sp = riders.sprung_fraction * p / GRAVITY_M_S2
    wb = 2 * math.pi * riders.body_freq_Hz
    k_s = m_sp * wb**2
    c_s = 2 * riders.body_zeta * m_sp * wb
    bodies = np.flatnonzero(m_sp > 0)
    nz = len(bodies)
    n = nd + nz
    v = speed_m_s
    kn = (np.pi * np.arange(1, n_iv) / span)[dyn]  # wavenumbers (1/m) of the dynamic modes
    norm = math.sqrt(2.0 / n_iv)

    t = np.asarray(t_rel_s, float)
    dt = float(t[1] - t[0])
    beta, gamma = 0.25, 0.5
    a0, a1 = 1 / (beta * dt**2), gamma / (beta * dt)

    def matrices(tk: float):
        x = v * tk - forces.offsets_m
        on = (x > 0) & (x < span)
        psi_all = _hat_shapes(s, x, h)  # (nf, n_int)
        psi = np.zeros((nf, n))
        psi[:, load_rows] = psi_all[:, dyn]
        ang = np.outer(x, kn)
        dpsi = np.zeros((nf, n))
        ddpsi = np.zeros((nf, n))
        dpsi[:, load_rows] = np.where(on[:, None], norm * kn * np.cos(ang), 0.0)
        ddpsi[:, load_rows] = np.where(on[:, None], -norm * kn**2 * np.sin(ang), 0.0)
        mm = np.zeros((n, n))
        cc = np.zeros((n, n))
        kk = np.zeros((n, n))
        mm[:nd, :nd], cc[:nd, :nd], kk[:nd, :nd] = md, cd, kd
        mu = m_un * on
        mm += (psi.T * mu) @ psi
        cc += (psi.T * (2 * v * mu)) @ dpsi
        kk += (psi.T * (v * v * mu)) @ ddpsi
        if nz:
            ks, cs = k_s[bodies] * on[bodies], c_s[bodies] * on[bodies]
            pb, dpb = psi[bodies], dpsi[bodies]
            zi = nd + np.arange(nz)
            kk += (pb.T * ks) @ pb + (pb.T * (cs * v)) @ dpb
            cc += (pb.T * cs) @ pb
            kk[:, zi] -= pb.T * ks
            cc[:, zi] -= pb.T * cs
            kk[zi, :] -= (pb * ks[:, None]) + (dpb * (cs * v)[:, None])
            cc[zi, :] -= pb * cs[:, None]
            kk[zi, zi] += ks
            cc[zi, zi] += cs
            mm[zi, zi] = m_sp[bodies]
        f = np.zeros(n)
        f[:nd] = -(psi[:, :nd].T @ (p * on))
        if nz:
            # off the span a body rests on the ground: keep it at rest
            off = ~on[bodies]
            kk[nd + np.flatnonzero(off), :] = 0.0
            cc[nd + np.flatnonzero(off), :] = 0.0
            kk[nd + np.flatnonzero(off), nd + np.flatnonzero(off)] = 1.0
        return mm, cc, kk, f, psi_all, on

    x_out = np.asarray(x_out_m, float)
    out_shapes = _hat_shapes(s, x_out, h)  # (n_out, n_int)
    k_stat = np.linalg.inv(k_b[stat]) if len(stat) else np.zeros((0, nb, nb))
    y = np.zeros((len(x_out), len(t)))
    u = np.zeros(n)
    vel = np.zeros(n)
    mm, cc, kk, f, psi_all, on = matrices(t[0])
    acc = np.linalg.solve(mm, f - cc @ vel - kk @ u)
    for step in range(len(t)):
        if step:
            mm, cc, kk, f, psi_all, on = matrices(t[step])
            k_eff = kk + a1 * cc + a0 * mm
            rhs = (
                f
                + mm @ (a0 * u + vel / (beta * dt) + (1 / (2 * beta) - 1) * acc)
                + cc @ (a1 * u + (gamma / beta - 1) * vel + dt * (gamma / (2 * beta) - 1) * acc)
            )
            u_new = np.linalg.solve(k_eff, rhs)
            acc_new = a0 * (u_new - u) - vel / (beta * dt) - (1 / (2 * beta) - 1) * acc
            vel = vel + dt * ((1 - gamma) * acc + gamma * acc_new)
            u, acc = u_new, acc_new
        y[:, step] = out_shapes[:, dyn] @ u[out_rows]
        if len(stat):
            # contact forces (up, on the track): weight, unsprung inertia, suspension
            w_c = psi_all[:, dyn] @ u[load_rows]
            a_c = psi_all[:, dyn] @ acc[load_rows]
            fc = -p * on - m_un * on * a_c
            if nz:
                zb = u[nd:]
                fc[bodies] += k_s[bodies] * on[bodies] * (zb - w_c[bodies])
            g = psi_all[:, stat].T @ fc  # (n_stat,) on the loaded beam
            load = np.zeros((len(stat), nb))
            load[:, load_beam] = g
            disp = np.einsum("sij,sj->si", k_stat, load)
            y[:, step] += out_shapes[:, stat] @ disp[:, 0]
    return y
