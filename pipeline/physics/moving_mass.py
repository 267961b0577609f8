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

    Returns
    -------
    numpy.ndarray
        ``(len(x_out_m), len(t_rel_s))``: the deflection (m, up) at the record's times.

    Notes
    -----
    The time-varying terms touch only the loaded beam's amplitudes of the integrated
    wavenumbers (``n_dyn`` of them) and the bodies, whose own block is diagonal; the bodies are
    eliminated at each step (a Schur complement), so each step solves ``n_dyn * n_beams``
    equations.  The matrices of many steps are formed at once; the recursion itself is a few
    small products per step.
    """
    basis = _split_basis(system, f_dyn_Hz)
    train = _moving_train(forces, riders, speed_m_s, basis)
    t_out = np.asarray(t_rel_s, float)
    scheme = _newmark(basis, len(train.bodies), t_out, max_step_s)
    hist = _integrate(basis, train, scheme)[:: scheme.sub]
    return _deflection(basis, train, scheme, hist, t_out, np.asarray(x_out_m, float))


@dataclass(frozen=True)
class _Basis:
    """The grid's sine basis split into integrated and static wavenumbers.

    Attributes
    ----------
    h, span : float
        Node spacing and span (m).
    n_iv : int
        Intervals of the grid.
    norm : float
        Scale ``sqrt(2 / n_iv)`` of the sine vectors.
    s : numpy.ndarray
        ``(n_int, n_int)``: the sine vectors at the interior nodes, one column per wavenumber.
    k_b : numpy.ndarray
        ``(n_int, n_beams, n_beams)``: each wavenumber's stiffness block (N/m).
    dyn, stat : numpy.ndarray
        The integrated and the static wavenumbers (indices into the columns of ``s``).
    load_beam : int
        The loaded beam: the track when there is a layer, else the bridge.
    kn : numpy.ndarray
        ``(n_dyn,)``: the integrated wavenumbers (1/m).
    md, cd, kd : numpy.ndarray
        ``(nd, nd)``, ``nd = n_dyn * n_beams``: mass (kg), damping (N s/m) and stiffness (N/m)
        of the integrated amplitudes, ordered (wavenumber, beam).
    lr, out_rows : numpy.ndarray
        ``(n_dyn,)``: the loaded beam's and the bridge's amplitudes among them.
    """

    h: float
    span: float
    n_iv: int
    norm: float
    s: np.ndarray
    k_b: np.ndarray
    dyn: np.ndarray
    stat: np.ndarray
    load_beam: int
    kn: np.ndarray
    md: np.ndarray
    cd: np.ndarray
    kd: np.ndarray
    lr: np.ndarray
    out_rows: np.ndarray


def _split_basis(system: System, f_dyn_Hz: float) -> _Basis:
    """The sine basis of ``system``, wavenumbers whose lowest frequency is at most
    ``f_dyn_Hz`` (Hz) integrated, the rest static; :class:`TimeVaryingError` if the structure
    does not decouple in it."""
    parts = sine_blocks(system)
    if parts is None:
        raise TimeVaryingError(
            "train_mass and vehicle_suspension need a structure that decouples in the sine "
            "basis: they cannot be combined with elastic_bearings or rotational_restraint"
        )
    m_b, c_b, k_b, _ = parts
    n_int, nb, _ = m_b.shape
    grid = system.grid
    n_iv = grid.n_intervals
    norm = math.sqrt(2.0 / n_iv)
    s = norm * np.sin(np.pi * np.outer(np.arange(1, n_iv), np.arange(1, n_iv)) / n_iv)
    w2 = np.array(
        [np.linalg.eigvals(np.linalg.solve(m_b[i], k_b[i])).real.min() for i in range(n_int)]
    )
    dyn = np.flatnonzero(np.sqrt(np.maximum(w2, 0)) <= 2 * math.pi * f_dyn_Hz)
    n_dyn = len(dyn)
    nd = n_dyn * nb
    md, cd, kd = np.zeros((nd, nd)), np.zeros((nd, nd)), np.zeros((nd, nd))
    for a, i in enumerate(dyn):
        sl = slice(a * nb, (a + 1) * nb)
        md[sl, sl], cd[sl, sl], kd[sl, sl] = m_b[i], c_b[i], k_b[i]
    return _Basis(
        h=grid.h,
        span=grid.span_m,
        n_iv=n_iv,
        norm=norm,
        s=s,
        k_b=k_b,
        dyn=dyn,
        stat=np.setdiff1d(np.arange(n_int), dyn),
        load_beam=nb - 1,
        kn=(np.pi * np.arange(1, n_iv) / grid.span_m)[dyn],
        md=md,
        cd=cd,
        kd=kd,
        lr=np.arange(n_dyn) * nb + (nb - 1),
        out_rows=np.arange(n_dyn) * nb,
    )


@dataclass(frozen=True)
class _Train:
    """The moving loads and what rides them.

    Attributes
    ----------
    v : float
        Speed (m/s).
    p, offsets : numpy.ndarray
        ``(n_loads,)``: the loads (N, down) and their offsets behind the front (m).
    m_un : numpy.ndarray
        ``(n_loads,)``: the unsprung masses (kg).
    bodies : numpy.ndarray
        ``(n_bodies,)``: the loads that carry a sprung body.
    m_sp, k_s, c_s : numpy.ndarray
        ``(n_bodies,)``: the bodies' masses (kg), spring stiffnesses (N/m) and dashpots (N s/m).
    table : tuple of numpy.ndarray
        The static modes' kernels of :func:`_static_kernel`.
    """

    v: float
    p: np.ndarray
    offsets: np.ndarray
    m_un: np.ndarray
    bodies: np.ndarray
    m_sp: np.ndarray
    k_s: np.ndarray
    c_s: np.ndarray
    table: tuple[np.ndarray, np.ndarray]

    def positions(self, tk: np.ndarray) -> np.ndarray:
        """``(T, n_loads)``: the loads' positions (m) along the span at the times ``tk`` (s)."""
        return self.v * tk[:, None] - self.offsets


def _moving_train(forces: Forces, riders: Riders, speed_m_s: float, basis: _Basis) -> _Train:
    """The loads of ``forces`` at ``speed_m_s`` (m/s) with the masses and bodies of
    ``riders``."""
    p = np.asarray(forces.loads_N, float)
    bodies = np.flatnonzero(riders.sprung_fraction * p > 0)
    m_sp = riders.sprung_fraction * p[bodies] / GRAVITY_M_S2
    wb = 2 * math.pi * riders.body_freq_Hz
    return _Train(
        v=speed_m_s,
        p=p,
        offsets=np.asarray(forces.offsets_m, float),
        m_un=riders.mass_fraction * p / GRAVITY_M_S2,
        bodies=bodies,
        m_sp=m_sp,
        k_s=m_sp * wb**2,
        c_s=2 * riders.body_zeta * m_sp * wb,
        table=_static_kernel(basis.k_b, basis.stat, basis.load_beam, basis.n_iv, basis.span),
    )


@dataclass(frozen=True)
class _Newmark:
    """Newmark's average-acceleration rule on the state ``(u, v, a)`` of the integrated
    amplitudes, then ``(u, v, a)`` of the bodies.

    Attributes
    ----------
    t : numpy.ndarray
        The integration times (s), ``sub`` steps per interval of the record.
    sub : int
        Steps per interval of the record.
    dt, gamma, a0, a1 : float
        The step (s), Newmark's ``gamma``, ``1 / (beta dt^2)`` (1/s^2) and
        ``gamma / (beta dt)`` (1/s).
    cx, cy : tuple of float
        The weights of ``(u, v, a)`` in the M- and the C-weighted combinations ``X`` and ``Y``.
    a_eff : numpy.ndarray
        ``(nd, nd)``: the structure's own effective stiffness ``K + a1 C + a0 M`` (N/m).
    n_state : int
        Length of the state.
    iu, iz : list of numpy.ndarray
        State indices of the amplitudes' and of the bodies' ``u``, ``v`` and ``a``.
    lu : list of numpy.ndarray
        State indices of the loaded beam's ``u``, ``v`` and ``a``.
    sel : numpy.ndarray
        ``(3, nd + n_bodies)``: ``iu`` and ``iz`` side by side.
    acc_map, vel_map : numpy.ndarray
        ``(nd + n_bodies, n_state)``: the new acceleration and velocity as maps of the old
        state, less their terms in the new displacement.
    """

    t: np.ndarray
    sub: int
    dt: float
    gamma: float
    a0: float
    a1: float
    cx: tuple[float, float, float]
    cy: tuple[float, float, float]
    a_eff: np.ndarray
    n_state: int
    iu: list[np.ndarray]
    iz: list[np.ndarray]
    lu: list[np.ndarray]
    sel: np.ndarray
    acc_map: np.ndarray
    vel_map: np.ndarray


def _newmark(basis: _Basis, nz: int, t_out: np.ndarray, max_step_s: float) -> _Newmark:
    """The rule for ``nz`` bodies at steps of at most ``max_step_s`` (s) dividing the
    intervals of ``t_out`` (s)."""
    sub = max(1, math.ceil((t_out[1] - t_out[0]) / max_step_s - 1e-9))
    dt = float(t_out[1] - t_out[0]) / sub
    beta, gamma = 0.25, 0.5
    a0, a1 = 1 / (beta * dt**2), gamma / (beta * dt)
    cx = (a0, 1 / (beta * dt), 1 / (2 * beta) - 1)
    nd = len(basis.md)
    ne = nd + nz
    iu = [np.arange(nd) + c * nd for c in range(3)]
    iz = [3 * nd + np.arange(nz) + c * nz for c in range(3)]
    sel = np.concatenate([iu, iz], axis=1)
    # Newmark's (v, a) from the new displacement d': a' = a0 (d' - d) - cx1 v - cx2 a
    acc_map = np.zeros((ne, 3 * ne))
    for c, coef in enumerate((-a0, -cx[1], -cx[2])):
        acc_map[np.arange(ne), sel[c]] = coef
    vel_map = dt * gamma * acc_map
    vel_map[np.arange(ne), sel[1]] += 1.0
    vel_map[np.arange(ne), sel[2]] += dt * (1 - gamma)
    return _Newmark(
        t=t_out[0] + dt * np.arange((len(t_out) - 1) * sub + 1),
        sub=sub,
        dt=dt,
        gamma=gamma,
        a0=a0,
        a1=a1,
        cx=cx,
        cy=(a1, gamma / beta - 1, dt * (gamma / (2 * beta) - 1)),
        a_eff=basis.kd + a1 * basis.cd + a0 * basis.md,
        n_state=3 * ne,
        iu=iu,
        iz=iz,
        lu=[col[basis.lr] for col in iu],
        sel=sel,
        acc_map=acc_map,
        vel_map=vel_map,
    )


def _shapes(basis: _Basis, train: _Train, tk: np.ndarray) -> tuple[np.ndarray, ...]:
    """Load shapes, slopes (1/m) and curvatures (1/m^2), ``(T, n_loads, n_dyn)`` each, at the
    times ``tk`` (s), and which loads are on the span, ``(T, n_loads)``."""
    x = train.positions(tk)
    on = (x > 0) & (x < basis.span)
    psi = _hat_shapes(basis.s[:, basis.dyn], x, basis.h)
    ang = x[..., None] * basis.kn
    psi1 = np.where(on[..., None], basis.norm * basis.kn * np.cos(ang), 0.0)
    psi2 = np.where(on[..., None], -basis.norm * basis.kn**2 * np.sin(ang), 0.0)
    return psi, psi1, psi2, on


def _weights(train: _Train, tk: np.ndarray, on: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Contact forces (N, up, ``(T, n_loads)``) of the weights and of the unsprung masses
    riding the static modes' quasi-static deflection, and the suspension forces (N, up on
    the bodies, ``(T, n_bodies)``) that deflection gives."""
    w_s, wd_s, a_s = _static_contact_motion(train.positions(tk), on, train.p, train.v, train.table)
    g_z = train.k_s * w_s[:, train.bodies] + train.c_s * wd_s[:, train.bodies]
    fc = -(train.p + train.m_un * a_s) * on
    fc[:, train.bodies] -= g_z
    return fc, g_z


@dataclass(frozen=True)
class _Coupling:
    """The time-varying terms of the steps into the times of a chunk, ``T`` of them.

    Attributes
    ----------
    on : numpy.ndarray
        ``(T, n_loads)``: which loads are on the span.
    psi : numpy.ndarray
        ``(T, n_loads, n_dyn)``: the load shapes.
    mt, ct : numpy.ndarray
        ``(T, n_dyn, n_dyn)``: the riders' mass (kg) and damping (N s/m) in the loaded rows.
    cs : numpy.ndarray
        ``(T, n_bodies)``: the dashpots (N s/m) of the bodies on the span.
    pb, pb_t : numpy.ndarray
        ``(T, n_bodies, n_dyn)``: the bodies' load shapes, and transposed.
    dz : numpy.ndarray
        ``(T, n_bodies)``: the bodies' (diagonal) block of the effective stiffness (N/m).
    b_l, cz : numpy.ndarray
        ``(T, n_dyn, n_bodies)`` and ``(T, n_bodies, n_dyn)``: the bodies' columns in the loaded
        rows and their rows in the loaded columns of the effective stiffness (N/m).
    s_eff : numpy.ndarray
        ``(T, nd, nd)``: the amplitudes' effective stiffness with the bodies eliminated (N/m).
    """

    on: np.ndarray
    psi: np.ndarray
    mt: np.ndarray
    ct: np.ndarray
    cs: np.ndarray
    pb: np.ndarray
    pb_t: np.ndarray
    dz: np.ndarray
    b_l: np.ndarray
    cz: np.ndarray
    s_eff: np.ndarray


def _coupling(basis: _Basis, train: _Train, scheme: _Newmark, tk: np.ndarray) -> _Coupling:
    """The riders' terms at the times ``tk`` (s)."""
    psi, psi1, psi2, on = _shapes(basis, train, tk)
    v, lr = train.v, basis.lr
    psi_t = np.swapaxes(psi * (train.m_un * on)[..., None], 1, 2)  # (T, n_dyn, n_loads)
    mt = psi_t @ psi
    ct = 2 * v * (psi_t @ psi1)
    kt = v * v * (psi_t @ psi2)
    onb = on[:, train.bodies]
    ks, cs = train.k_s * onb, train.c_s * onb
    pb, pb1 = psi[:, train.bodies], psi1[:, train.bodies]
    pb_t = np.swapaxes(pb, 1, 2)
    ct = ct + (pb_t * cs[:, None]) @ pb
    kt = kt + (pb_t * ks[:, None]) @ pb + (pb_t * (cs * v)[:, None]) @ pb1
    kc = ks + scheme.a1 * cs
    # a body off the span rests on the ground: its row is z = 0 (ones on the diagonal)
    dz = kc + np.where(onb, 0.0, 1.0) + scheme.a0 * train.m_sp
    b_l = -pb_t * kc[:, None]
    cz = -(kc[..., None] * pb + (cs * v)[..., None] * pb1)
    s_eff = np.broadcast_to(scheme.a_eff, (len(tk), *scheme.a_eff.shape)).copy()
    s_eff[:, lr[:, None], lr] += kt + scheme.a1 * ct + scheme.a0 * mt - b_l @ (cz / dz[..., None])
    return _Coupling(
        on=on, psi=psi, mt=mt, ct=ct, cs=cs, pb=pb, pb_t=pb_t, dz=dz, b_l=b_l, cz=cz, s_eff=s_eff
    )


def _rhs_maps(
    basis: _Basis, train: _Train, scheme: _Newmark, cp: _Coupling
) -> tuple[np.ndarray, np.ndarray]:
    """Newmark's right-hand side ``M X + C Y`` as maps of the state: the amplitudes' rows
    (bodies eliminated), ``(T, nd, n_state)``, and the bodies', ``(T, n_bodies, n_state)``."""
    lr = basis.lr
    rq = np.zeros((len(cp.on), len(basis.md), scheme.n_state))
    rz = np.zeros((len(cp.on), len(train.bodies), scheme.n_state))
    diag = np.arange(len(train.bodies))
    for c in range(3):
        cx, cy, lu, iz = scheme.cx[c], scheme.cy[c], scheme.lu[c], scheme.iz[c]
        rq[:, :, scheme.iu[c]] = cx * basis.md + cy * basis.cd
        rq[:, lr[:, None], lu] += cx * cp.mt + cy * cp.ct
        rq[:, lr[:, None], iz] -= cy * cp.pb_t * cp.cs[:, None]
        rz[:, :, lu] -= cy * cp.cs[..., None] * cp.pb
        rz[:, diag, iz] += cx * train.m_sp + cy * cp.cs
    rq[:, lr] -= cp.b_l @ (rz / cp.dz[..., None])
    return rq, rz


def _transitions(
    basis: _Basis, train: _Train, scheme: _Newmark, tk: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each step's affine map ``state' = phi @ state + f`` into the times ``tk`` (s):
    ``phi`` ``(T, n_state, n_state)`` and ``f`` ``(T, n_state)``."""
    cp = _coupling(basis, train, scheme, tk)
    rq, rz = _rhs_maps(basis, train, scheme, cp)
    lr, sel = basis.lr, scheme.sel
    s_inv = np.linalg.inv(cp.s_eff)
    fc_w, g_z = _weights(train, tk, cp.on)
    f_l = np.einsum("tja,tj->ta", cp.psi, fc_w) - np.einsum("tai,ti->ta", cp.b_l, g_z / cp.dz)
    gq = s_inv @ rq
    fq = np.einsum("tia,ta->ti", s_inv[:, :, lr], f_l)
    d_new = np.concatenate([gq, (rz - cp.cz @ gq[:, lr]) / cp.dz[..., None]], axis=1)
    d_f = np.concatenate([fq, (g_z - np.einsum("tja,ta->tj", cp.cz, fq[:, lr])) / cp.dz], axis=1)
    phi = np.empty((len(tk), scheme.n_state, scheme.n_state))
    f = np.empty((len(tk), scheme.n_state))
    phi[:, sel[0]] = d_new
    phi[:, sel[1]] = scheme.dt * scheme.gamma * scheme.a0 * d_new + scheme.vel_map
    phi[:, sel[2]] = scheme.a0 * d_new + scheme.acc_map
    f[:, sel[0]] = d_f
    f[:, sel[1]] = scheme.dt * scheme.gamma * scheme.a0 * d_f
    f[:, sel[2]] = scheme.a0 * d_f
    return phi, f


def _initial_state(basis: _Basis, train: _Train, scheme: _Newmark) -> np.ndarray:
    """The state at rest at the first time: the acceleration the loads give."""
    lr, t0 = basis.lr, scheme.t[:1]
    psi0, _, _, on0 = _shapes(basis, train, t0)
    m0 = basis.md.copy()
    m0[lr[:, None], lr] += np.swapaxes(psi0[0] * (train.m_un * on0[0])[:, None], 0, 1) @ psi0[0]
    rhs0 = np.zeros(len(basis.md))
    rhs0[lr] = psi0[0].T @ _weights(train, t0, on0)[0][0]
    state = np.zeros(scheme.n_state)
    state[scheme.iu[2]] = np.linalg.solve(m0, rhs0)
    return state


def _integrate(basis: _Basis, train: _Train, scheme: _Newmark) -> np.ndarray:
    """``(len(scheme.t), n_state)``: the state at every integration time."""
    t, nt = scheme.t, len(scheme.t)
    hist = np.zeros((nt, scheme.n_state))
    state = _initial_state(basis, train, scheme)
    hist[0] = state
    # with nothing on the span the map is the structure's own: formed once
    x_all = train.positions(t)
    loaded = np.flatnonzero(np.any((x_all > 0) & (x_all < basis.span), axis=1)[1:]) + 1
    powers = _powers(_transitions(basis, train, scheme, np.array([-1e9]))[0][0], OFF_BLOCK)
    where = np.full(nt, -1)
    where[loaded] = np.arange(len(loaded))
    chunk_steps = max(16, int(4e6 // scheme.n_state**2))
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
            chunk = t[loaded[block * chunk_steps : (block + 1) * chunk_steps]]
            phi, f = _transitions(basis, train, scheme, chunk)
        i = j - block * chunk_steps
        state = phi[i] @ state + f[i]
        hist[k] = state
        k += 1
    return hist


def _deflection(
    basis: _Basis,
    train: _Train,
    scheme: _Newmark,
    hist: np.ndarray,
    t: np.ndarray,
    x_out: np.ndarray,
) -> np.ndarray:
    """``(n_out, len(t))``: the bridge's deflection (m, up) at ``x_out`` (m) from the states
    ``hist`` at the record's times ``t`` (s), the static wavenumbers' response included."""
    out_shapes = _hat_shapes(basis.s, x_out, basis.h)  # (n_out, n_int)
    y = out_shapes[:, basis.dyn] @ hist[:, scheme.iu[0][basis.out_rows]].T
    if len(basis.stat):
        y += _static_response(basis, train, scheme, hist, t, out_shapes)
    return y


def _static_response(
    basis: _Basis,
    train: _Train,
    scheme: _Newmark,
    hist: np.ndarray,
    t: np.ndarray,
    out_shapes: np.ndarray,
) -> np.ndarray:
    """``(n_out, len(t))``: the static wavenumbers' deflection (m, up) under the contact
    forces, read by ``out_shapes`` (the outputs' hat shapes, ``(n_out, n_int)``)."""
    # nodal static influence: deflection at x_out of a unit load on node i of the loaded beam
    k_stat = np.linalg.inv(basis.k_b[basis.stat])[:, 0, basis.load_beam]
    g_nodes = (out_shapes[:, basis.stat] * k_stat) @ basis.s[:, basis.stat].T  # (n_out, n_int)
    q = np.stack([hist[:, col] for col in scheme.lu], axis=1)  # (nt, 3, n_dyn)
    z = np.stack([hist[:, scheme.iz[0]], hist[:, scheme.iz[1]]], axis=1)  # (nt, 2, n_bodies)
    y = np.empty((len(out_shapes), len(t)))
    for c0 in range(0, len(t), CHUNK_STEPS):
        sl = slice(c0, c0 + CHUNK_STEPS)
        fc = _contact_forces(basis, train, t[sl], q[sl], z[sl])
        g_x = _hat_shapes(g_nodes.T, train.positions(t[sl]), basis.h)  # (T, n_loads, n_out)
        y[:, sl] = np.einsum("tjo,tj->ot", g_x, fc)
    return y


def _contact_forces(
    basis: _Basis, train: _Train, tk: np.ndarray, q: np.ndarray, z: np.ndarray
) -> np.ndarray:
    """``(T, n_loads)``: the contact forces (N, up, on the loaded beam) at the times ``tk``
    (s) -- weight, unsprung inertia, suspension -- given the loaded beam's ``(u, v, a)``,
    ``q`` ``(T, 3, n_dyn)``, and the bodies' ``(u, v)``, ``z`` ``(T, 2, n_bodies)``."""
    psi, psi1, psi2, on = _shapes(basis, train, tk)
    v, bodies = train.v, train.bodies
    uq, vq, aq = (q[:, j][:, None, :] for j in range(3))
    w_c = np.sum(psi * uq, axis=-1)
    wd_c = np.sum(psi * vq + v * psi1 * uq, axis=-1)
    a_c = np.sum(psi * aq + 2 * v * psi1 * vq + v * v * psi2 * uq, axis=-1)
    fc = _weights(train, tk, on)[0] - train.m_un * on * a_c
    spring = train.k_s * (z[:, 0] - w_c[:, bodies])
    dashpot = train.c_s * (z[:, 1] - wd_c[:, bodies])
    fc[:, bodies] += on[:, bodies] * (spring + dashpot)
    return fc
