"""A train-track-bridge finite-element model written from scratch (numpy/scipy only).

Deck and rail are two Hermite-cubic Euler-Bernoulli beams (consistent masses).  The rail is one
continuous beam from ``x = -A`` (left approach) over the deck to ``x = L + A`` (right approach),
pinned only at its two far ends; it rests on a distributed Kelvin layer: over ``[0, L]`` the
ballast between rail and deck (``k_f``, ``c_f`` per metre of track, consistent matrices), over
the approaches the embankment between rail and rigid ground (``k_e``, ``c_e``).  The deck rests
on a vertical spring per support (or is pinned); its end rotations are free and there is no
hinge or pin in the rail at the deck's ends.

Deck damping is modal: ``C_d = M_d Phi diag(2 zeta_i omega_i) Phi^T M_d`` over every mode of the
deck on its bearings (deck alone), with a ratio per mode.  Axles are moving point forces on the
rail (Hermite-consistent nodal loads); optionally their mass moves with them (implicit, with the
convective terms, by a Woodbury update of the step's effective matrix) and sprung bodies ride on
them.  Time stepping: Newmark average acceleration at a fixed step.

Nothing here imports the product (pipeline/, stages/, storage/, schemas/, ballast/) or
tests/reference/.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

G = 9.81


@dataclass(frozen=True)
class Structure:
    """Deck, rail, layers and bearings (SI units)."""

    span_m: float = 19.85
    deck_mass_kg_m: float = 28015.0
    deck_EI_Nm2: float = 1.3068e11
    rail_mass_kg_m: float = 120.42  # two UIC60 rails, 60.21 kg/m each
    rail_EI_Nm2: float = 2 * 210e9 * 3055e-8  # two UIC60 rails, I = 3055 cm^4 each
    kf_Pa: float = 490.0e6  # ballast on the deck, per metre of track
    cf_Pas: float = 14.5e6
    ke_Pa: float = 1.0e8  # embankment track modulus on the approaches
    ce_Pas: float = 2.0e5
    approach_m_min: float = 10.0
    bearing_k_N_m: float = math.inf  # per support; inf = pinned
    zeta_modes: tuple[float, ...] = ()  # deck modal damping, ratio of mode 1, 2, ...
    zeta_rest: float = 0.0  # ratio of every deck mode beyond zeta_modes
    n_deck: int = 80  # elements on the span (even: a node at midspan)

    @property
    def h(self) -> float:
        return self.span_m / self.n_deck

    @property
    def n_approach(self) -> int:
        return math.ceil(self.approach_m_min / self.h - 1e-9) + 4

    @property
    def approach_m(self) -> float:
        return self.n_approach * self.h


def beam_element(EI: float, m: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Hermite cubic element stiffness and consistent mass (w1, th1, w2, th2)."""
    k = (
        EI
        / h**3
        * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
    )
    mm = (
        m
        * h
        / 420.0
        * np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
    )
    return k, mm


def hermite(xi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shape functions and their first and second x-derivatives at local xi in [0, 1]
    (arrays of shape (len(xi), 4))."""
    xi = np.asarray(xi, float)
    n = np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            h * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            h * (-(xi**2) + xi**3),
        ],
        axis=1,
    )
    d1 = np.stack(
        [
            (-6 * xi + 6 * xi**2) / h,
            1 - 4 * xi + 3 * xi**2,
            (6 * xi - 6 * xi**2) / h,
            -2 * xi + 3 * xi**2,
        ],
        axis=1,
    )
    d2 = np.stack(
        [(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h, (6 - 12 * xi) / h**2, (-2 + 6 * xi) / h],
        axis=1,
    )
    return n, d1, d2


class Assembly:
    """The global matrices.  DOFs: rail nodes 0..nr-1 (w, theta) first, then deck nodes."""

    def __init__(self, s: Structure):
        self.s = s
        h = s.h
        na, nd = s.n_approach, s.n_deck
        self.nr_el = 2 * na + nd
        self.nr_nodes = self.nr_el + 1
        self.nd_nodes = nd + 1
        self.x_rail = -s.approach_m + h * np.arange(self.nr_nodes)
        self.x_rail_left = -s.approach_m
        n_full = 2 * (self.nr_nodes + self.nd_nodes)
        self.deck0 = 2 * self.nr_nodes
        K = np.zeros((n_full, n_full))
        M = np.zeros((n_full, n_full))
        C = np.zeros((n_full, n_full))
        kr, mr = beam_element(s.rail_EI_Nm2, s.rail_mass_kg_m, h)
        kd, md = beam_element(s.deck_EI_Nm2, s.deck_mass_kg_m, h)
        _, nn = beam_element(1.0, 1.0, h)  # int N N^T dx
        for e in range(self.nr_el):
            r = np.arange(2 * e, 2 * e + 4)
            K[np.ix_(r, r)] += kr
            M[np.ix_(r, r)] += mr
            on_deck = na <= e < na + nd
            if on_deck:
                d = self.deck0 + np.arange(2 * (e - na), 2 * (e - na) + 4)
                blk = np.concatenate([r, d])
                lay = np.block([[nn, -nn], [-nn, nn]])
                K[np.ix_(blk, blk)] += s.kf_Pa * lay
                C[np.ix_(blk, blk)] += s.cf_Pas * lay
                K[np.ix_(d, d)] += kd
                M[np.ix_(d, d)] += md
            else:
                K[np.ix_(r, r)] += s.ke_Pa * nn
                C[np.ix_(r, r)] += s.ce_Pas * nn
        fixed = [0, 2 * (self.nr_nodes - 1)]  # the rail's far ends: pinned
        d_left, d_right = self.deck0, self.deck0 + 2 * nd
        if math.isinf(s.bearing_k_N_m):
            fixed += [d_left, d_right]
        else:
            K[d_left, d_left] += s.bearing_k_N_m
            K[d_right, d_right] += s.bearing_k_N_m
        free = np.setdiff1d(np.arange(n_full), fixed)
        self.n_full = n_full
        self.free = free
        self.index = -np.ones(n_full, dtype=int)
        self.index[free] = np.arange(len(free))
        self.K = K[np.ix_(free, free)]
        self.M = M[np.ix_(free, free)]
        self.C = C[np.ix_(free, free)]
        # the deck alone (on its bearings): its modes carry the modal damping
        self.deck_dofs = np.array([self.index[d] for d in range(self.deck0, n_full)])
        self.deck_dofs = self.deck_dofs[self.deck_dofs >= 0]
        if s.zeta_modes or s.zeta_rest:
            Kd = np.zeros((2 * self.nd_nodes, 2 * self.nd_nodes))
            Md = np.zeros_like(Kd)
            for e in range(nd):
                r = np.arange(2 * e, 2 * e + 4)
                Kd[np.ix_(r, r)] += kd
                Md[np.ix_(r, r)] += md
            if math.isinf(s.bearing_k_N_m):
                keep = np.setdiff1d(np.arange(2 * self.nd_nodes), [0, 2 * nd])
            else:
                Kd[0, 0] += s.bearing_k_N_m
                Kd[2 * nd, 2 * nd] += s.bearing_k_N_m
                keep = np.arange(2 * self.nd_nodes)
            Kd, Md = Kd[np.ix_(keep, keep)], Md[np.ix_(keep, keep)]
            lam, phi = scipy.linalg.eigh(Kd, Md)
            om = np.sqrt(np.maximum(lam, 0.0))
            zeta = np.full(len(om), s.zeta_rest)
            k = min(len(s.zeta_modes), len(om))
            zeta[:k] = s.zeta_modes[:k]
            B = Md @ phi
            Cd = (B * (2 * zeta * om)) @ B.T
            self.C[np.ix_(self.deck_dofs, self.deck_dofs)] += Cd
            self.deck_modes_Hz = om / (2 * np.pi)
            self.deck_modes_zeta = zeta
        mid_node = nd // 2
        self.out_dof = self.index[self.deck0 + 2 * mid_node]

    def rail_shape(self, x: np.ndarray):
        """For rail positions x (inside the rail): free-DOF indices (k, 4) and N, N', N''."""
        h = self.s.h
        u = (np.asarray(x, float) - self.x_rail_left) / h
        e = np.clip(np.floor(u).astype(int), 0, self.nr_el - 1)
        xi = u - e
        n, d1, d2 = hermite(xi, h)
        dofs = self.index[2 * e[:, None] + np.arange(4)[None, :]]
        # pinned DOFs (index -1) carry no load: zero their shape values
        mask = dofs >= 0
        dofs = np.where(mask, dofs, 0)
        return dofs, n * mask, d1 * mask, d2 * mask

    def deck_shape_matrix(self, x: np.ndarray) -> np.ndarray:
        """Rows: the deck's vertical displacement at x (on [0, L]) as a map of the free DOFs."""
        h = self.s.h
        u = np.asarray(x, float) / h
        e = np.clip(np.floor(u).astype(int), 0, self.s.n_deck - 1)
        xi = u - e
        n, _, _ = hermite(xi, h)
        out = np.zeros((len(u), len(self.free)))
        for i in range(len(u)):
            for j in range(4):
                g = self.index[self.deck0 + 2 * e[i] + j]
                if g >= 0:
                    out[i, g] += n[i, j]
        return out


@dataclass(frozen=True)
class Train:
    """Axles: distance behind the front (m), load (N), speed (m/s), entry time of the front at
    x = 0 (s, on the integration clock); optional moving mass and sprung bodies per axle."""

    offsets_m: tuple[float, ...]
    loads_N: tuple[float, ...]
    speed_m_s: float
    t_entry_s: float
    mass_fraction: float = 0.0  # axle mass moving with the load, fraction of P / g
    sprung_fraction: float = 0.0  # body on a suspension, fraction of P / g
    body_freq_Hz: float = 1.5
    body_zeta: float = 0.15


def simulate(
    s: Structure, train: Train, t_out: np.ndarray, dt: float, asm: Assembly | None = None
) -> np.ndarray:
    """The deck's midspan deflection (m, up) at times ``t_out`` (s, multiples of ``dt``,
    increasing), Newmark average acceleration from rest at t = 0."""
    asm = asm or Assembly(s)
    beta, gamma = 0.25, 0.5
    a0 = 1 / (beta * dt**2)
    a1 = gamma / (beta * dt)
    a2 = 1 / (beta * dt)
    a3 = 1 / (2 * beta) - 1
    a4 = gamma / beta - 1
    a5 = dt / 2 * (gamma / beta - 2)
    K, M, C = asm.K, asm.M, asm.C
    Keff = K + a1 * C + a0 * M
    if train.mass_fraction > 0:
        Kinv = np.linalg.inv(Keff)  # dense: the Woodbury update needs its columns

        def solve(b):
            return Kinv @ b

    else:
        lu = scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(Keff))
        solve = lu.solve
    Ms = scipy.sparse.csr_matrix(M)
    Cs = scipy.sparse.csr_matrix(C)
    n = len(asm.free)
    u = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)
    off = np.asarray(train.offsets_m, float)
    P = np.asarray(train.loads_N, float)
    V = train.speed_m_s
    x_lo, x_hi = asm.x_rail_left, asm.x_rail_left + asm.nr_el * s.h
    step_out = np.rint(np.asarray(t_out) / dt).astype(np.int64)
    if np.any(np.abs(step_out * dt - t_out) > 1e-9):
        raise ValueError("output times must be multiples of dt")
    n_steps = int(step_out[-1])
    out = np.zeros(len(t_out))
    # the first step any axle is on the rail, and nothing moves before it
    t_first = train.t_entry_s + x_lo / V
    k0 = max(0, math.floor(t_first / dt) - 1)
    m_ax = train.mass_fraction * P / G
    ms_body = train.sprung_fraction * P / G
    w_b = 2 * np.pi * train.body_freq_Hz
    ks = ms_body * w_b**2
    cs = 2 * train.body_zeta * ms_body * w_b
    sprung = train.sprung_fraction > 0
    zb = np.zeros(len(P))  # body displacement relative to its static position (up)
    vb = np.zeros(len(P))
    ab = np.zeros(len(P))
    fc = np.zeros(len(P))  # suspension force on the rail (up), from the last step
    j = int(np.searchsorted(step_out, k0 + 1))
    out[:j] = 0.0
    for k in range(k0 + 1, n_steps + 1):
        t = k * dt
        x = V * (t - train.t_entry_s) - off
        on = (x > x_lo) & (x < x_hi)
        rhs = Ms @ (a0 * u + a2 * v + a3 * a) + Cs @ (a1 * u + a4 * v + a5 * a)
        if np.any(on):
            idx = np.flatnonzero(on)
            dofs, nsh, d1, d2 = asm.rail_shape(x[idx])
            f = -P[idx] + (fc[idx] if sprung else 0.0)
            np.add.at(rhs, dofs.ravel(), (nsh * f[:, None]).ravel())
            if train.mass_fraction > 0:
                # inertia of the moving masses: -m (N^T u'' + 2 V N'^T u' + V^2 N''^T u) at
                # step end, with u'' and u' the Newmark expressions in u_{n+1}: the effective
                # matrix gains sum_k m_k N_k (a0 N_k + 2 V a1 N'_k + V^2 N''_k)^T; the known
                # parts go to the right-hand side.
                mk = m_ax[idx]
                # known parts of acceleration and velocity at n+1
                acc_known = -(a0 * u + a2 * v + a3 * a)
                vel_known = -(a1 * u + a4 * v + a5 * a)
                r = len(idx)
                row = a0 * nsh + 2 * V * a1 * d1 + V**2 * d2  # V_k^T on the element's DOFs
                cst = np.einsum("ij,ij->i", nsh, acc_known[dofs]) + 2 * V * np.einsum(
                    "ij,ij->i", d1, vel_known[dofs]
                )
                np.add.at(rhs, dofs.ravel(), (-(mk * cst)[:, None] * nsh).ravel())
                # (Keff + U V^T)^{-1} rhs by Woodbury on the dense inverse; U_k = m_k N_k
                y = Kinv @ rhs
                KU = np.einsum("nij,ij->ni", Kinv[:, dofs], mk[:, None] * nsh)
                cap = np.eye(r) + np.einsum("ij,ijk->ik", row, KU[dofs])
                vy = np.einsum("ij,ij->i", row, y[dofs])
                u_new = y - KU @ np.linalg.solve(cap, vy)
            else:
                u_new = solve(rhs)
        else:
            u_new = solve(rhs)
        a_new = a0 * (u_new - u) - a2 * v - a3 * a
        v = v + dt * ((1 - gamma) * a + gamma * a_new)
        u, a = u_new, a_new
        if sprung and np.any(on):
            # bodies: m z'' + cs (z' - wc') + ks (z - wc) = 0, Newmark per body with the
            # contact motion at the step's end; the force on the rail enters the next step
            # (the suspension is 1.5 Hz against a 0.1 ms step)
            wc = np.einsum("ij,ij->i", nsh, u[dofs])
            vc = np.einsum("ij,ij->i", nsh, v[dofs]) + V * np.einsum("ij,ij->i", d1, u[dofs])
            mb, kb, cb = ms_body[idx], ks[idx], cs[idx]
            z, zv, za = zb[idx], vb[idx], ab[idx]
            keff = kb + a1 * cb + a0 * mb
            # cs acts on z' - wc': the contact's motion is a known force on the body
            rb = (
                kb * wc
                + cb * vc
                + mb * (a0 * z + a2 * zv + a3 * za)
                + cb * (a1 * z + a4 * zv + a5 * za)
            )
            z_new = rb / keff
            za_new = a0 * (z_new - z) - a2 * zv - a3 * za
            zv_new = zv + dt * ((1 - gamma) * za + gamma * za_new)
            zb[idx], vb[idx], ab[idx] = z_new, zv_new, za_new
            fc[idx] = kb * (z_new - wc) + cb * (zv_new - vc)
        while j < len(step_out) and step_out[j] == k:
            out[j] = u[asm.out_dof]
            j += 1
    return out


def modes(s: Structure, n_max: int = 6, f_max_Hz: float = 60.0):
    """Undamped modes of the whole model (deck + track, bearings): frequencies (Hz) and
    mass-normalised shapes (free DOFs x modes), those below f_max_Hz, at most n_max."""
    asm = Assembly(s)
    lam, phi = scipy.linalg.eigh(asm.K, asm.M, subset_by_value=(0.0, (2 * np.pi * f_max_Hz) ** 2))
    f = np.sqrt(lam) / (2 * np.pi)
    return asm, f[:n_max], phi[:, :n_max]
