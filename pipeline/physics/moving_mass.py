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
step, at steps of at most :data:`MAX_STEP_S` (a record's sample interval is divided).  The
shapes that load and read the grid are the hat-interpolated sine vectors, exactly as the LTI
path loads its nodes; their slope and curvature in the convective terms are those of the
continuous sines.

The static wavenumbers carry a share of the contact point's motion too: their quasi-static
deflection under the weights moves with the loads, and its curvature (a tenth of ``w''`` under
a load at midspan lies beyond the fourth wavenumber) enters the unsprung masses' convective
acceleration.  :func:`_static_contact_motion` adds it (issue 13; docs/physics.md).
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
    """``x.shape + (n_cols,)``: the columns of ``s`` interpolated by hats at ``x`` (zero off the
    span); ``s`` holds the values at the interior nodes."""
    n_int = s.shape[0]
    padded = np.vstack([np.zeros((1, s.shape[1])), s, np.zeros((1, s.shape[1]))])
    u = np.asarray(x, float) / h
    i = np.floor(u).astype(int)
    on = (i >= 0) & (i <= n_int)
    i = np.where(on, i, 0)
    frac = np.where(on, u - i, 0.0)[..., None]
    return np.where(on[..., None], (1 - frac) * padded[i] + frac * padded[i + 1], 0.0)


MAX_STEP_S = 2.5e-4
"""Longest Newmark step (s).  The average-acceleration rule lengthens a period by
``(omega dt)^2 / 12``; with the train's whole mass riding an undamped bridge, the bridge rings
near resonance for the whole passage, and at 1 ms that phase error reached 18 um at midspan by
the end of a 7.6 s record (issue 13).  A quarter of the step leaves a sixteenth of it, for
about 3.7 times the run time (docs/physics.md); pass ``max_step_s`` to trade back."""


def _static_kernel(
    k_b: np.ndarray, stat: np.ndarray, load_beam: int, n_iv: int, span: float
) -> tuple[np.ndarray, np.ndarray]:
    """The static modes' kernels at ``s`` from ``-2 L`` to ``2 L`` every ``h / 8`` (m), rows
    ``sum_n c_n (cos(k_n s) / 2, k_n sin(k_n s), 2 k_n^2 cos(k_n s))`` with the compliances
    ``c_n = (2/N) / K_n`` (m/N); see :func:`_static_contact_motion`."""
    s = np.linspace(-2.0 * span, 2.0 * span, 32 * n_iv + 1)
    if len(stat) == 0:
        return s, np.zeros((3, len(s)))
    kst = np.pi * (stat + 1) / span
    c_n = (2.0 / n_iv) * np.linalg.inv(k_b[stat])[:, load_beam, load_beam]
    cos, sin = np.cos(np.outer(s, kst)), np.sin(np.outer(s, kst))
    return s, np.stack([cos @ (c_n / 2), sin @ (c_n * kst), cos @ (2 * c_n * kst**2)])


def _static_contact_motion(
    x: np.ndarray, on: np.ndarray, p: np.ndarray, v: float, table: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacement (m), velocity (m/s) and acceleration (m/s^2), up, ``(T, n_loads)`` each, of
    every contact point from the static modes under the weights.

    They deflect by ``w_j = -sum_k G_s(x_j, x_k) P_k``, ``G_s(a, b) = sum_n c_n sin(k_n a)
    sin(k_n b) = sum_n c_n (cos(k_n (a - b)) - cos(k_n (a + b))) / 2``; all loads move at ``v``,
    so only ``a + b`` moves and ``dw_j/dt = -v sum_k P_k sum_n c_n k_n sin(k_n (x_j + x_k))``,
    ``d^2 w_j/dt^2 = -v^2 sum_k P_k sum_n 2 c_n k_n^2 cos(k_n (x_j + x_k))``.  The static
    modes' share of the inertia and suspension forces is left out (second order).
    """
    out = np.zeros((3, *x.shape))
    for b in range(0, len(x), CONTACT_BLOCK):
        rows = slice(b, b + CONTACT_BLOCK)
        act = np.flatnonzero(on[rows].any(axis=0))  # a load off the span adds nothing
        if act.size:
            xa, ona = x[rows][:, act], on[rows][:, act]
            out[:, rows, act] = _pair_sums(xa, ona, p[act], v, table)
    return out[0], out[1], out[2]


#: Steps whose contact motion is formed together, over the loads on the span in them.
CONTACT_BLOCK = 256


def _pair_sums(
    x: np.ndarray, on: np.ndarray, p: np.ndarray, v: float, table: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """``(3, T, n_loads)``: the sums of :func:`_static_contact_motion` over the given loads."""
    s_tab, g_tab = table
    plus = _uniform_lookup(s_tab, g_tab, x[..., :, None] + x[..., None, :])
    minus = _uniform_lookup(s_tab, g_tab[:1], x[..., :, None] - x[..., None, :])[0]
    pon = p * on
    w = -np.einsum("tjk,tk->tj", minus - plus[0], pon)
    wd = -v * np.einsum("tjk,tk->tj", plus[1], pon)
    a = -v * v * np.einsum("tjk,tk->tj", plus[2], pon)
    return np.stack([w * on, wd * on, a * on])


def _uniform_lookup(s_tab: np.ndarray, rows: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``rows`` (tabulated on the uniform ``s_tab``) interpolated linearly at ``s`` (clipped to
    the table), ``(len(rows),) + s.shape``."""
    u = np.clip((s - s_tab[0]) / (s_tab[1] - s_tab[0]), 0.0, len(s_tab) - 1.000001)
    i = u.astype(np.intp)
    frac = u - i
    return rows[:, i] * (1.0 - frac) + rows[:, i + 1] * frac


#: Steps off the span advanced together by the powers of the structure's own map.
OFF_BLOCK = 256


def _powers(phi: np.ndarray, n: int) -> np.ndarray:
    """``(n, m, m)``: ``phi``, ``phi^2``, ..., ``phi^n``."""
    out = np.empty((n, *phi.shape))
    out[0] = phi
    for i in range(1, n):
        out[i] = phi @ out[i - 1]
    return out


def _run_length(where: np.ndarray, k: int) -> int:
    """Steps from ``k`` on with nothing on the span (``where < 0``)."""
    ahead = np.flatnonzero(where[k : k + OFF_BLOCK] >= 0)
    return int(ahead[0]) if ahead.size else OFF_BLOCK


CHUNK_STEPS = 1000
"""Steps whose matrices are formed together (memory ~ CHUNK_STEPS * n_loads * n_modes)."""


def simulate_time_varying(
    system: System,
    forces: Forces,
    speed_m_s: float,
    t_rel_s: np.ndarray,
    riders: Riders,
    x_out_m: np.ndarray,
    *,
    f_dyn_Hz: float = 200.0,
    max_step_s: float = MAX_STEP_S,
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
    max_step_s : float
        Longest integration step (s); each interval of ``t_rel_s`` is divided into equal steps.

    Notes
    -----
    The time-varying terms touch only the loaded beam's amplitudes of the integrated
    wavenumbers (``n_dyn`` of them) and the bodies, whose own block is diagonal; the bodies are
    eliminated at each step (a Schur complement), so each step solves ``n_dyn * n_beams``
    equations.  The matrices of many steps are formed at once; the recursion itself is a few
    small products per step.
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
    norm = math.sqrt(2.0 / n_iv)
    s = norm * np.sin(np.pi * np.outer(np.arange(1, n_iv), np.arange(1, n_iv)) / n_iv)
    w2 = np.array(
        [np.linalg.eigvals(np.linalg.solve(m_b[i], k_b[i])).real.min() for i in range(n_int)]
    )
    dyn = np.flatnonzero(np.sqrt(np.maximum(w2, 0)) <= 2 * math.pi * f_dyn_Hz)
    stat = np.setdiff1d(np.arange(n_int), dyn)
    n_dyn = len(dyn)
    load_beam = nb - 1  # the track when there is a layer, else the bridge
    nd = n_dyn * nb
    # dynamic coordinates ordered (wavenumber, beam)
    md = np.zeros((nd, nd))
    cd = np.zeros((nd, nd))
    kd = np.zeros((nd, nd))
    for a, i in enumerate(dyn):
        sl = slice(a * nb, (a + 1) * nb)
        md[sl, sl], cd[sl, sl], kd[sl, sl] = m_b[i], c_b[i], k_b[i]
    lr = np.arange(n_dyn) * nb + load_beam  # the loaded beam's amplitudes
    out_rows = np.arange(n_dyn) * nb  # the bridge's amplitudes

    p = np.asarray(forces.loads_N, float)
    offsets = np.asarray(forces.offsets_m, float)
    m_un = riders.mass_fraction * p / GRAVITY_M_S2
    bodies = np.flatnonzero(riders.sprung_fraction * p > 0)
    m_sp = riders.sprung_fraction * p[bodies] / GRAVITY_M_S2
    wb = 2 * math.pi * riders.body_freq_Hz
    k_s = m_sp * wb**2
    c_s = 2 * riders.body_zeta * m_sp * wb
    v = speed_m_s
    kn = (np.pi * np.arange(1, n_iv) / span)[dyn]  # wavenumbers (1/m) of the dynamic modes
    s_dyn = s[:, dyn]
    table = _static_kernel(k_b, stat, load_beam, n_iv, span)

    t_out = np.asarray(t_rel_s, float)
    sub = max(1, math.ceil((t_out[1] - t_out[0]) / max_step_s - 1e-9))
    dt = float(t_out[1] - t_out[0]) / sub
    t = t_out[0] + dt * np.arange((len(t_out) - 1) * sub + 1)
    nt = len(t)
    beta, gamma = 0.25, 0.5
    a0, a1 = 1 / (beta * dt**2), gamma / (beta * dt)
    cx = (a0, 1 / (beta * dt), 1 / (2 * beta) - 1)  # X = M-weighted combination of (u, v, a)
    cy = (a1, gamma / beta - 1, dt * (gamma / (2 * beta) - 1))  # Y: the C-weighted one
    a_eff0 = kd + a1 * cd + a0 * md
    nz = len(bodies)
    ne = nd + nz
    n_state = 3 * ne  # (u, v, a) of the modal amplitudes, then (u, v, a) of the bodies
    iu = [np.arange(nd) + c * nd for c in range(3)]  # state indices of u, v, a
    iz = [3 * nd + np.arange(nz) + c * nz for c in range(3)]  # and of the bodies'
    lu = [col[lr] for col in iu]
    sel = np.concatenate([iu, iz], axis=1)  # (3, ne)
    # Newmark's (v, a) from the new displacement d': a' = a0 (d' - d) - cx1 v - cx2 a
    acc_map = np.zeros((ne, n_state))
    for c, coef in enumerate((-a0, -cx[1], -cx[2])):
        acc_map[np.arange(ne), sel[c]] = coef
    vel_map = dt * gamma * acc_map
    vel_map[np.arange(ne), sel[1]] += 1.0
    vel_map[np.arange(ne), sel[2]] += dt * (1 - gamma)

    def shapes(tk: np.ndarray) -> tuple[np.ndarray, ...]:
        """Load shapes, slopes and curvatures ``(T, n_loads, n_dyn)`` at the times ``tk``."""
        x = v * tk[:, None] - offsets
        on = (x > 0) & (x < span)
        psi = _hat_shapes(s_dyn, x, h)
        ang = x[..., None] * kn
        psi1 = np.where(on[..., None], norm * kn * np.cos(ang), 0.0)
        psi2 = np.where(on[..., None], -norm * kn**2 * np.sin(ang), 0.0)
        return psi, psi1, psi2, on

    def weights(tk: np.ndarray, on: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Contact forces (N, up, ``(T, n_loads)``) of the weights and of the unsprung masses
        riding the static modes' quasi-static deflection, and the suspension forces (N, up on
        the bodies, ``(T, n_bodies)``) that deflection gives."""
        w_s, wd_s, a_s = _static_contact_motion(v * tk[:, None] - offsets, on, p, v, table)
        g_z = k_s * w_s[:, bodies] + c_s * wd_s[:, bodies]
        fc = -(p + m_un * a_s) * on
        fc[:, bodies] -= g_z
        return fc, g_z

    def transitions(tk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each step's affine map ``state' = phi @ state + f`` into the times ``tk``, and the
        loaded beam's unsprung mass matrix there."""
        psi, psi1, psi2, on = shapes(tk)
        n_c = len(tk)
        mu = m_un * on
        psi_t = np.swapaxes(psi * mu[..., None], 1, 2)  # (T, n_dyn, nf)
        mt = psi_t @ psi
        ct = 2 * v * (psi_t @ psi1)
        kt = v * v * (psi_t @ psi2)
        onb = on[:, bodies]
        ks, cs = k_s * onb, c_s * onb
        pb, pb1 = psi[:, bodies], psi1[:, bodies]
        pb_t = np.swapaxes(pb, 1, 2)  # (T, n_dyn, nz)
        ct = ct + (pb_t * cs[:, None]) @ pb
        kt = kt + (pb_t * ks[:, None]) @ pb + (pb_t * (cs * v)[:, None]) @ pb1
        kc = ks + a1 * cs
        # a body off the span rests on the ground: its row is z = 0 (ones on the diagonal)
        dz = kc + np.where(onb, 0.0, 1.0) + a0 * m_sp
        b_l = -pb_t * kc[:, None]  # the bodies' columns of K_eff in the loaded rows
        cz = -(kc[..., None] * pb + (cs * v)[..., None] * pb1)  # their rows, loaded columns
        s_eff = np.broadcast_to(a_eff0, (n_c, nd, nd)).copy()
        s_eff[:, lr[:, None], lr] += kt + a1 * ct + a0 * mt - b_l @ (cz / dz[..., None])
        # Newmark's right-hand side M X + C Y as a map of the state
        rq = np.zeros((n_c, nd, n_state))
        rz = np.zeros((n_c, nz, n_state))
        diag = np.arange(nz)
        for c in range(3):
            rq[:, :, iu[c]] = cx[c] * md + cy[c] * cd
            rq[:, lr[:, None], lu[c]] += cx[c] * mt + cy[c] * ct
            rq[:, lr[:, None], iz[c]] -= cy[c] * pb_t * cs[:, None]
            rz[:, :, lu[c]] -= cy[c] * cs[..., None] * pb
            rz[:, diag, iz[c]] += cx[c] * m_sp + cy[c] * cs
        rq[:, lr] -= b_l @ (rz / dz[..., None])
        s_inv = np.linalg.inv(s_eff)
        fc_w, g_z = weights(tk, on)
        f_l = np.einsum("tja,tj->ta", psi, fc_w) - np.einsum("tai,ti->ta", b_l, g_z / dz)
        gq = s_inv @ rq
        fq = np.einsum("tia,ta->ti", s_inv[:, :, lr], f_l)
        d_new = np.concatenate([gq, (rz - cz @ gq[:, lr]) / dz[..., None]], axis=1)
        d_f = np.concatenate([fq, (g_z - np.einsum("tja,ta->tj", cz, fq[:, lr])) / dz], axis=1)
        phi = np.empty((n_c, n_state, n_state))
        f = np.empty((n_c, n_state))
        phi[:, sel[0]] = d_new
        phi[:, sel[1]] = dt * gamma * a0 * d_new + vel_map
        phi[:, sel[2]] = a0 * d_new + acc_map
        f[:, sel[0]] = d_f
        f[:, sel[1]] = dt * gamma * a0 * d_f
        f[:, sel[2]] = a0 * d_f
        return phi, f, mt

    hist = np.zeros((nt, n_state))
    state = np.zeros(n_state)
    psi0, _, _, on0 = shapes(t[:1])
    m0 = md.copy()
    m0[lr[:, None], lr] += np.swapaxes(psi0[0] * (m_un * on0[0])[:, None], 0, 1) @ psi0[0]
    rhs0 = np.zeros(nd)
    rhs0[lr] = psi0[0].T @ weights(t[:1], on0)[0][0]
    state[iu[2]] = np.linalg.solve(m0, rhs0)  # at rest: the acceleration the loads give
    hist[0] = state
    # with nothing on the span the map is the structure's own: formed once
    x_all = v * t[:, None] - offsets
    loaded = np.flatnonzero(np.any((x_all > 0) & (x_all < span), axis=1)[1:]) + 1
    phi_off = transitions(np.array([-1e9]))[0][0]
    where = np.full(nt, -1)
    where[loaded] = np.arange(len(loaded))
    chunk_steps = max(16, int(4e6 // n_state**2))
    powers = _powers(phi_off, OFF_BLOCK)
    block, phi, f = -1, None, None
    k = 1
    while k < nt:
        j = where[k]
        if j < 0:
            # off the span: the structure's own map, many steps at once by its powers
            m = min(OFF_BLOCK, nt - k, _run_length(where, k))
            hist[k : k + m] = powers[:m] @ state
            state = hist[k + m - 1]
            k += m
            continue
        if j // chunk_steps != block:
            block = j // chunk_steps
            phi, f, _ = transitions(t[loaded[block * chunk_steps : (block + 1) * chunk_steps]])
        i = j - block * chunk_steps
        state = phi[i] @ state + f[i]
        hist[k] = state
        k += 1
    hist, t = hist[::sub], t_out
    nt = len(t)
    hist_q = np.stack([hist[:, col] for col in lu], axis=1)  # (nt, 3, n_dyn)
    hist_out = hist[:, iu[0][out_rows]]
    hist_z = np.stack([hist[:, iz[0]], hist[:, iz[1]]], axis=1)

    x_out = np.asarray(x_out_m, float)
    out_shapes = _hat_shapes(s, x_out, h)  # (n_out, n_int)
    y = out_shapes[:, dyn] @ hist_out.T
    if len(stat):
        # nodal static influence: deflection at x_out of a unit load on node i of the loaded beam
        k_stat = np.linalg.inv(k_b[stat])[:, 0, load_beam]
        g_nodes = (out_shapes[:, stat] * k_stat) @ s[:, stat].T  # (n_out, n_int)
        for c0 in range(0, nt, CHUNK_STEPS):
            sl = slice(c0, c0 + CHUNK_STEPS)
            psi, psi1, psi2, on = shapes(t[sl])
            uq, vq, aq = (hist_q[sl, j][:, None, :] for j in range(3))
            w_c = np.sum(psi * uq, axis=-1)
            wd_c = np.sum(psi * vq + v * psi1 * uq, axis=-1)
            a_c = np.sum(psi * aq + 2 * v * psi1 * vq + v * v * psi2 * uq, axis=-1)
            # contact forces (up, on the loaded beam): weight, unsprung inertia, suspension
            fc = weights(t[sl], on)[0] - m_un * on * a_c
            onb = on[:, bodies]
            zb, zbd = hist_z[sl, 0], hist_z[sl, 1]
            fc[:, bodies] += onb * (k_s * (zb - w_c[:, bodies]) + c_s * (zbd - wd_c[:, bodies]))
            g_x = _hat_shapes(g_nodes.T, v * t[sl, None] - offsets, h)  # (T, nf, n_out)
            y[:, sl] += np.einsum("tjo,tj->ot", g_x, fc)
    return y
