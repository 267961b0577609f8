"""An independent FE model of a deck on elastic bearings under a track held at the abutments.

Written from scratch for tests/physics/test_track_held_supports.py; it imports nothing from
``pipeline/``.  Hermite-cubic Euler-Bernoulli elements throughout:

* the deck, ``0 <= x <= L``, on a vertical spring ``k_b`` per support (or pinned);
* the rail, continuous from ``-A`` to ``L + A``, on a Winkler/Kelvin layer: over the deck
  between rail and deck (``k_f``, ``c_f``), over the approaches between rail and rigid ground
  (``k_e``, ``c_e``: the embankment); the rail's far ends are free (``A`` is many decay lengths).

Consistent element matrices (stiffness ``EI/h^3 [...]``, mass and layer ``m h/420 [...]``);
loads are Hermite-consistent point forces on the rail; time stepping is Newmark's average
acceleration with one sparse factorization.  Units SI, w positive down in this module (the
returned deflections are positive up, like the pipeline's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.linalg


@dataclass(frozen=True)
class TrackFE:
    """Deck, bearings and held track; ``k_bearing_N_m = inf`` pins the deck."""

    span_m: float = 19.85
    deck_mass_kg_m: float = 28015.0
    deck_EI_Nm2: float = 1.3068e11
    rail_mass_kg_m: float = 20.0
    rail_EI_Nm2: float = 1.7493e6
    kf_Pa: float = 490.49e6
    cf_Pas: float = 14.50e6
    ke_Pa: float = 490.49e6
    ce_Pas: float = 14.50e6
    k_bearing_N_m: float = 5e9
    approach_m: float = 10.0
    n_span: int = 160

    @property
    def h(self) -> float:
        return self.span_m / self.n_span

    @property
    def n_approach(self) -> int:
        return int(np.ceil(self.approach_m / self.h))

    def _layout(self):
        nd = self.n_span + 1  # deck nodes
        na = self.n_approach
        nr = self.n_span + 2 * na + 1  # rail nodes, first at -na h
        return nd, na, nr

    def rail_x(self) -> np.ndarray:
        _, na, nr = self._layout()
        return (np.arange(nr) - na) * self.h

    def matrices(self):
        """Sparse M, C, K over [deck w, theta per node] + [rail w, theta per node]."""
        h = self.h
        nd, na, nr = self._layout()
        n = 2 * (nd + nr)
        ke = (
            np.array(
                [
                    [12, 6 * h, -12, 6 * h],
                    [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                    [-12, -6 * h, 12, -6 * h],
                    [6 * h, 2 * h * h, -6 * h, 4 * h * h],
                ]
            )
            / h**3
        )
        me = (
            np.array(
                [
                    [156, 22 * h, 54, -13 * h],
                    [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                    [54, 13 * h, 156, -22 * h],
                    [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
                ]
            )
            * h
            / 420.0
        )
        rows, cols, km, mm, cm = [], [], [], [], []

        def add(dofs_a, dofs_b, block, kind):
            r = np.repeat(dofs_a, 4)
            c = np.tile(dofs_b, 4)
            rows.append(r)
            cols.append(c)
            z = np.zeros(16)
            km.append(block.ravel() if kind == "k" else z)
            mm.append(block.ravel() if kind == "m" else z)
            cm.append(block.ravel() if kind == "c" else z)

        def deck(e):
            return np.array([2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3])

        def rail(e):
            b = 2 * nd
            return b + np.array([2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3])

        for e in range(self.n_span):
            d = deck(e)
            add(d, d, self.deck_EI_Nm2 * ke, "k")
            add(d, d, self.deck_mass_kg_m * me, "m")
        for e in range(nr - 1):
            r = rail(e)
            add(r, r, self.rail_EI_Nm2 * ke, "k")
            add(r, r, self.rail_mass_kg_m * me, "m")
            if na <= e < na + self.n_span:  # over the deck: the layer between rail and deck
                d = deck(e - na)
                for value, kind in ((self.kf_Pa, "k"), (self.cf_Pas, "c")):
                    add(r, r, value * me, kind)
                    add(d, d, value * me, kind)
                    add(r, d, -value * me, kind)
                    add(d, r, -value * me, kind)
            else:  # over the approach: on the embankment (rigid ground)
                add(r, r, self.ke_Pa * me, "k")
                add(r, r, self.ce_Pas * me, "c")
        rows_a, cols_a = np.concatenate(rows), np.concatenate(cols)

        def mat(vals):
            return scipy.sparse.csc_array((np.concatenate(vals), (rows_a, cols_a)), shape=(n, n))

        k, m, c = mat(km), mat(mm), mat(cm)
        fixed = []
        if np.isfinite(self.k_bearing_N_m):
            spring = scipy.sparse.csc_array(
                ([self.k_bearing_N_m] * 2, ([0, 2 * (nd - 1)], [0, 2 * (nd - 1)])), shape=(n, n)
            )
            k = k + spring
        else:
            fixed = [0, 2 * (nd - 1)]
        free = np.setdiff1d(np.arange(n), fixed)
        return m, c, k, free

    def load_vector(self, x_m: np.ndarray, load_N: np.ndarray) -> np.ndarray:
        """``(n_dofs, len(x))`` consistent nodal loads (downward positive) of point forces on
        the rail at ``x`` (outside the modelled rail: none)."""
        h = self.h
        nd, na, nr = self._layout()
        n = 2 * (nd + nr)
        x = np.atleast_1d(np.asarray(x_m, float))
        p = np.broadcast_to(np.asarray(load_N, float), x.shape)
        out = np.zeros((n, len(x)))
        s = x / h + na
        e = np.floor(s).astype(int)
        on = (e >= 0) & (e < nr - 1)
        e = np.clip(e, 0, nr - 2)
        xi = s - e
        shapes = np.stack(
            [
                1 - 3 * xi**2 + 2 * xi**3,
                h * (xi - 2 * xi**2 + xi**3),
                3 * xi**2 - 2 * xi**3,
                h * (-(xi**2) + xi**3),
            ]
        )
        cols = np.arange(len(x))
        for j in range(4):
            dof = 2 * nd + 2 * e + j
            np.add.at(out, (dof[on], cols[on]), (p * shapes[j])[on])
        return out

    def outputs(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Deck deflection at midspan (m, positive up) and the two bearing reactions (N)."""
        nd = self.n_span + 1
        mid = 2 * (self.n_span // 2)
        out = {"w_mid_m": -u[mid]}
        if np.isfinite(self.k_bearing_N_m):
            out["R_left_N"] = self.k_bearing_N_m * u[0]
            out["R_right_N"] = self.k_bearing_N_m * u[2 * (nd - 1)]
        return out

    def static(self, x_m: np.ndarray, load_N: float) -> dict[str, np.ndarray]:
        """The influence lines: one force ``load_N`` at each position ``x_m`` (static).

        By Maxwell-Betti (K is symmetric): one solve per output, ``K z = e``, then each
        output is ``z . f(x)``."""
        assert self.n_span % 2 == 0
        _, _, k, free = self.matrices()
        n = k.shape[0]
        nd = self.n_span + 1
        picks = [2 * (self.n_span // 2), 0, 2 * (nd - 1)]  # midspan, the two bearings
        e = np.zeros((n, 3))
        e[picks, [0, 1, 2]] = 1.0
        z = np.zeros((n, 3))
        lu = scipy.sparse.linalg.splu(k[free][:, free].tocsc())
        z[free] = lu.solve(e[free])
        u_picked = z.T @ self.load_vector(x_m, load_N)  # (3, len(x)): w at those DOFs
        u = np.zeros((n, u_picked.shape[1]))
        u[picks] = u_picked
        return self.outputs(u)

    def dynamic(
        self,
        offsets_m: np.ndarray,
        loads_N: np.ndarray,
        speed_m_s: float,
        t_s: np.ndarray,
        dt_s: float = 1e-4,
        t0_s: float | None = None,
    ) -> dict[str, np.ndarray]:
        """Forces at ``x = v t - offset`` crossing from rest; outputs at the times ``t_s``
        (multiples of ``dt_s`` after ``t0_s``, default: the first force 12 m before the deck)."""
        m, c, k, free = self.matrices()
        t0 = -12.0 / speed_m_s if t0_s is None else t0_s
        n_steps = round((t_s[-1] - t0) / dt_s) + 1
        times = t0 + dt_s * np.arange(n_steps)
        mf, cf, kf = (a[free][:, free].tocsc() for a in (m, c, k))
        eff = scipy.sparse.linalg.splu((kf + 4 / dt_s**2 * mf + 2 / dt_s * cf).tocsc())
        n = k.shape[0]

        h = self.h
        nd, na, nr = self._layout()
        where = np.full(n, -1)
        where[free] = np.arange(len(free))
        offsets = np.asarray(offsets_m, float)
        p = np.asarray(loads_N, float)

        def force(t):
            f = np.zeros(len(free))
            s = (speed_m_s * t - offsets) / h + na
            e = np.floor(s).astype(int)
            on = (e >= 0) & (e < nr - 1)
            if not on.any():
                return f
            e, xi, pk = e[on], s[on] - e[on], p[on]
            shapes = (
                1 - 3 * xi**2 + 2 * xi**3,
                h * (xi - 2 * xi**2 + xi**3),
                3 * xi**2 - 2 * xi**3,
                h * (-(xi**2) + xi**3),
            )
            for j in range(4):
                np.add.at(f, where[2 * nd + 2 * e + j], pk * shapes[j])
            return f

        u = np.zeros(len(free))
        v = np.zeros(len(free))
        a = np.zeros(len(free))
        want = np.rint((np.asarray(t_s) - t0) / dt_s).astype(int)
        rec = {i: None for i in want}
        full = np.zeros(n)
        for step in range(1, n_steps):
            f = force(times[step])
            rhs = f + mf @ (4 / dt_s**2 * u + 4 / dt_s * v + a) + cf @ (2 / dt_s * u + v)
            u_new = eff.solve(rhs)
            v_new = 2 / dt_s * (u_new - u) - v
            a = 4 / dt_s**2 * (u_new - u) - 4 / dt_s * v - a
            u, v = u_new, v_new
            if step in rec:
                full[free] = u
                rec[step] = full.copy()
        us = np.stack([rec[i] if rec[i] is not None else np.zeros(n) for i in want], axis=1)
        return self.outputs(us)
