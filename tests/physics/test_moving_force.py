"""A constant force crossing the bare beam: Fryba's solution, the static limit, Radau."""

import numpy as np
import pytest

from pipeline.physics.assembly import Beam, StructureSpec, assemble
from pipeline.physics.closed_forms import (
    beam_frequency_hz,
    moving_force_response,
    static_deflection,
)
from pipeline.physics.fd import Grid
from pipeline.physics.lti import ExactSolver, simulate_ivp
from pipeline.physics.model import default_dx
from pipeline.physics.paper import EI_NM2, MASS_KG_M, SPAN_M
from pipeline.physics.trains import Forces, nodal_loads

P = 100e3
ONE = Forces(np.array([0.0]), np.array([P]))
F1 = float(beam_frequency_hz(1, SPAN_M, EI_NM2, MASS_KG_M))
V0 = P * SPAN_M**3 / (48 * EI_NM2)
ALPHA_F = [0.05, 0.1, 0.2, 0.3, 0.5, 0.6, 0.8, 1.0, 1.5]
#: the closed form: DAF max_t w(L/2) / v0 for a constant force (25 modes).
DAF_TABLE = {
    0.0: [1.048, 1.097, 1.065, 1.411, 1.705, 1.731, 1.679, 1.548, 1.167],
    0.02: [1.026, 1.068, 1.048, 1.381, 1.659, 1.682, 1.625, 1.501, 1.136],
}


def bare(zeta: float = 0.0, n_intervals: int | None = None):
    n = n_intervals or round(SPAN_M / default_dx(SPAN_M))
    grid = Grid(SPAN_M, n)
    system = assemble(StructureSpec(grid, Beam(MASS_KG_M, EI_NM2), bridge_zeta=zeta))
    return grid, system, ExactSolver(system)


def crossing(grid, solver, speed, t):
    dt = t[1] - t[0]
    u = nodal_loads(ONE, speed, t, grid.x_nodes)
    return -solver.run(u, dt, solver.output_matrix(np.array([SPAN_M / 2])))[0]


@pytest.mark.parametrize("zeta", [0.0, 0.02])
def test_matches_fryba_within_half_a_percent_of_peak(zeta):
    """docs/physics.md: the history within 0.07-0.4 % of the peak at the default grid, the DAF
    within 0.11 % of the three-decimal table."""
    grid, _, solver = bare(zeta)
    for alpha_f, daf_ref in zip(ALPHA_F, DAF_TABLE[zeta], strict=True):
        v = alpha_f * 2 * F1 * SPAN_M
        dt = min(1e-3, grid.h / (4 * v))
        t = np.arange(0.0, SPAN_M / v + 2 / F1, dt)
        w = crossing(grid, solver, v, t)
        ref = moving_force_response(
            t,
            SPAN_M / 2,
            P_N=P,
            speed_m_s=v,
            span_m=SPAN_M,
            EI_Nm2=EI_NM2,
            mass_kg_m=MASS_KG_M,
            zeta=zeta,
        )
        assert np.abs(w - ref).max() <= 0.005 * np.abs(ref).max(), alpha_f
        # the DAF table (3 decimals), sampled finely enough for the peak
        assert w.max() / V0 == pytest.approx(daf_ref, rel=1.5e-3), alpha_f


def test_slow_crossing_tends_to_the_static_influence_line():
    grid, system, solver = bare()
    c = system.output_matrix(np.array([SPAN_M / 2]))
    gaps = []
    for v in (0.25, 0.5, 1.0):
        dt = grid.h / (8 * v)
        t = np.arange(0.0, SPAN_M / v, dt)
        u = nodal_loads(ONE, v, t, grid.x_nodes)
        w = solver.run(u, dt, solver.output_matrix(np.array([SPAN_M / 2])))[0]
        w_static = (c @ np.linalg.solve(system.K, system.load_matrix() @ u))[0]
        gaps.append(np.abs(w - w_static).max() / np.abs(w_static).max())
    # the dynamic part vanishes linearly with the speed
    np.testing.assert_allclose(np.array(gaps[1:]) / gaps[:-1], 2.0, rtol=0.05)
    assert gaps[0] < 1e-3


@pytest.mark.parametrize("n_intervals", [40, 80, 160])
def test_static_influence_line_is_second_order(n_intervals):
    grid, system, _ = bare(n_intervals=n_intervals)
    a = np.linspace(0.0, SPAN_M, 4 * n_intervals + 1) + 0.37 * grid.h / 4
    a = a[a <= SPAN_M]
    u = nodal_loads(ONE, 1.0, a, grid.x_nodes)
    w = -(
        system.output_matrix(np.array([SPAN_M / 2]))
        @ np.linalg.solve(system.K, system.load_matrix() @ u)
    )[0]
    exact = np.array(
        [static_deflection(np.array([SPAN_M / 2]), ai, P, SPAN_M, EI_NM2)[0] for ai in a]
    )
    # measured: the error is 2 / N^2 of the peak, at every N
    assert np.abs(w - exact).max() / exact.max() <= 2.0 / n_intervals**2 * 1.001
    assert w.max() == pytest.approx(V0, rel=2.0 / n_intervals**2)


def test_exact_solver_agrees_with_radau():
    grid, system, solver = bare(0.02, n_intervals=40)
    v = 0.3 * 2 * F1 * SPAN_M
    t = np.arange(0.0, SPAN_M / v + 1 / F1, 1e-3)
    w = crossing(grid, solver, v, t)
    c = solver.output_matrix(np.array([SPAN_M / 2]))
    y, _ = simulate_ivp(
        system,
        lambda tt: nodal_loads(ONE, v, [tt], grid.x_nodes)[:, 0],
        t,
        c,
        method="Radau",
        rtol=1e-8,
        atol=1e-12,
    )
    assert np.abs(w + y[0]).max() <= 1e-3 * np.abs(w).max()
