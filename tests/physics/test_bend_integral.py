"""The exact solver is exact between samples: against a tight ``solve_ivp`` of the same
equations at a coarse output rate.

A moving force's nodal load bends every time the force crosses a node, between the output
samples; the solver integrates those bends exactly (``ExactSolver._kink_forcing`` in
pipeline/physics/lti.py, the bends from ``load_kinks`` in pipeline/physics/trains.py).  Without
them the load would be taken as linear between samples, which at a 2 ms step is off by 6e-4 of
the peak here (measured); with them the two agree to 2e-12 of it, the reference's own error.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import APPROACH_M, Train

DT_S = 2e-3
#: the reference's relative tolerance; the comparison allows a hundred times its error
RTOL = 1e-10


def _short_case() -> BridgeCase:
    table = {
        "vehicles": [
            {
                "name": "car",
                "length_m": 7.0,
                "axle_offsets_m": [1.0, 3.1, 5.3],
                "axle_loads_kN": [150.0, 120.0, 160.0],
            }
        ]
    }
    train = Train.from_manifest("three-axles", table)
    return BridgeCase(10.0, 8000.0, 2e10, train, 31.0, (5.0, 3.3))


def _model() -> Model:
    return Model(_short_case(), [("bridge_damping", {"zeta": 0.02})], dx_m=1.0)


def _reference(model: Model, values: dict, t_s: np.ndarray) -> np.ndarray:
    """``M x'' + C x' + K x = f(t)`` by DOP853 from rest, output at ``t_s``; ``f`` is each
    force shared by the hats of the interior nodes (pinned supports carry the rest), evaluated
    at every stage time: nothing is sampled."""
    system = model.system(values)
    lc = model.load_case(values)
    forces, v = lc.forces, lc.speed_m_s
    dofs = system.load_dofs
    inner = dofs >= 0
    x_inner, h = model.grid.x_nodes[inner], model.grid.h
    m_inv = np.linalg.inv(system.M)
    n = system.n_dofs

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = v * t - np.asarray(forces.offsets_m)
        hats = np.maximum(0.0, 1.0 - np.abs(x_inner[:, None] - x[None, :]) / h)
        f = np.zeros(n)
        f[dofs[inner]] = -hats @ np.asarray(forces.loads_N)
        return np.concatenate([y[n:], m_inv @ (f - system.C @ y[n:] - system.K @ y[:n])])

    t0 = -(APPROACH_M + 1.0) / v
    sol = solve_ivp(
        rhs, (t0, t_s[-1]), np.zeros(2 * n), method="DOP853", t_eval=t_s, rtol=RTOL, atol=1e-16
    )
    assert sol.success, sol.message
    return system.output_matrix(np.array(model.case.x_out_m)) @ sol.y[:n]


@pytest.fixture(scope="module")
def solutions():
    model = _model()
    values = model.values({"base.t_entry_s": 0.0})
    t_s = np.arange(0.0, 0.7, DT_S)
    return model.simulate(t_s, values), _reference(model, values, t_s)


def test_exact_solver_matches_a_tight_reference_at_a_coarse_output_rate(solutions):
    ours, ref = solutions
    peak = np.abs(ref).max()
    assert peak > 1e-4  # the train is on the span: a real deflection is compared
    assert np.abs(ours - ref).max() < 100 * RTOL * peak
