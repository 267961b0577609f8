"""Benchmark: the time-varying path (``train_mass`` + ``vehicle_suspension``) against scipy's RK45.

The paper's bridge (2 % Rayleigh damping), its lumped train at 110 km/h, each load carrying an
unsprung mass of 0.6 of its weight and a sprung body of 0.5 on a 2 Hz, 20 % suspension; 1 kHz
output at midspan.  The baseline integrates the same equations (every sine wavenumber of the
grid, the bodies, the convective terms; matrices formed at each right-hand-side call) with RK45
(rtol 1e-6, atol 1e-9) over a short window and is compared per simulated second.  Ours runs
twice: with every wavenumber integrated (the same equations; the difference is Newmark's step)
and as the pipeline runs it (wavenumbers above 200 Hz static).

Run by hand: ``python benchmarks/bench_moving_mass.py [--json] [--repeats N] [--rk45-seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from pipeline.physics import paper
from pipeline.physics.model import Model
from pipeline.physics.moving_mass import (
    GRAVITY_M_S2,
    Riders,
    _hat_shapes,
    simulate_time_varying,
)
from pipeline.physics.sine_basis import sine_blocks
from pipeline.physics.trains import clearing_time_s

RIDERS = Riders(mass_fraction=0.6, sprung_fraction=0.5, body_freq_Hz=2.0, body_zeta=0.2)


def rk45(system, forces, v: float, t: np.ndarray, riders: Riders, x_out: np.ndarray):
    """The same coupled equations in every wavenumber, by RK45; returns (wall s, w, nfev)."""
    m_b, c_b, k_b, _ = sine_blocks(system)
    n_int = m_b.shape[0]
    assert m_b.shape[1] == 1, "the baseline is written for one beam (no layer)"
    grid = system.grid
    h, span, n_iv = grid.h, grid.span_m, grid.n_intervals
    norm = math.sqrt(2.0 / n_iv)
    s = norm * np.sin(np.pi * np.outer(np.arange(1, n_iv), np.arange(1, n_iv)) / n_iv)
    kn = np.pi * np.arange(1, n_iv) / span
    md, cd, kd = (np.diag(a[:, 0, 0]) for a in (m_b, c_b, k_b))
    p = forces.loads_N
    m_un = riders.mass_fraction * p / GRAVITY_M_S2
    m_sp = riders.sprung_fraction * p / GRAVITY_M_S2
    wb = 2 * math.pi * riders.body_freq_Hz
    k_s, c_s = m_sp * wb**2, 2 * riders.body_zeta * m_sp * wb
    nz = len(p)

    def rhs(tt: float, y: np.ndarray) -> np.ndarray:
        q, z, qd, zd = y[:n_int], y[n_int : n_int + nz], y[n_int + nz : 2 * n_int + nz], y[-nz:]
        x = v * tt - forces.offsets_m
        on = (x > 0) & (x < span)
        psi = _hat_shapes(s, x, h)
        ang = np.outer(x, kn)
        psi1 = np.where(on[:, None], norm * kn * np.cos(ang), 0.0)
        psi2 = np.where(on[:, None], -norm * kn**2 * np.sin(ang), 0.0)
        mu = m_un * on
        mm = md + (psi.T * mu) @ psi
        w_c, wd_c = psi @ q, psi @ qd + v * (psi1 @ q)
        spring = on * (k_s * (z - w_c) + c_s * (zd - wd_c))  # up on the beam, down on the body
        f = psi.T @ (-p * on + spring) - (psi.T * mu) @ (2 * v * (psi1 @ qd) + v * v * (psi2 @ q))
        qdd = np.linalg.solve(mm, f - cd @ qd - kd @ q)
        zdd = np.where(on, -spring / m_sp, 0.0)
        return np.concatenate([qd, zd, qdd, zdd])

    t0 = time.perf_counter()
    sol = solve_ivp(
        rhs, (t[0], t[-1]), np.zeros(2 * (n_int + nz)), "RK45", t_eval=t, rtol=1e-6, atol=1e-9
    )
    wall = time.perf_counter() - t0
    return wall, _hat_shapes(s, x_out, h) @ sol.y[:n_int], int(sol.nfev)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rk45-seconds", type=float, default=0.5)
    args = ap.parse_args()
    model = Model(paper.paper_case(), ["bridge_damping"])
    v = model.values({"base.t_entry_s": 0.0})
    lc = model.load_case(v)
    forces, speed = lc.forces, lc.speed_m_s
    system = model.system(v)
    x_out = np.array([paper.MIDSPAN_M])
    t = np.arange(0.0, clearing_time_s(forces, speed, model.case.span_m) + 1.0, 1e-3)

    def ours(f_dyn: float) -> tuple[float, np.ndarray]:
        times, w = [], None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            w = simulate_time_varying(system, forces, speed, t, RIDERS, x_out, f_dyn_Hz=f_dyn)[0]
            times.append(time.perf_counter() - t0)
        return statistics.median(times), w

    wall_all, w_all = ours(1e9)
    wall_200, w_200 = ours(200.0)
    n = round(args.rk45_seconds * 1000) + 1
    wall_rk, w_rk, nfev = rk45(system, forces, speed, t[:n], RIDERS, x_out)
    simulated = t[-1] - t[0]
    rk_per_s = wall_rk / (t[n - 1] - t[0])
    peak = float(np.abs(w_all).max())
    out = {
        "record_s": float(simulated),
        "ours_all_wavenumbers_s": wall_all,
        "ours_pipeline_s": wall_200,
        "rk45_s_per_simulated_s": rk_per_s,
        "rk45_nfev": nfev,
        "speedup_all_wavenumbers": rk_per_s / (wall_all / simulated),
        "speedup_pipeline": rk_per_s / (wall_200 / simulated),
        "max_diff_all_vs_rk45_um": float(np.abs(w_all[:n] - w_rk[0]).max() * 1e6),
        "max_diff_pipeline_vs_rk45_um": float(np.abs(w_200[:n] - w_rk[0]).max() * 1e6),
        "max_diff_pipeline_vs_all_um": float(np.abs(w_200 - w_all).max() * 1e6),
        "peak_um": peak * 1e6,
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for k, val in out.items():
        print(f"{k:>32}: {val}")


if __name__ == "__main__":
    main()
