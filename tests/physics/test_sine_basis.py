"""The sine-basis modal form and the truncated solver against the dense exact forms."""

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.lti import ExactSolver, state_matrices
from pipeline.physics.modal_form import ModalForm
from pipeline.physics.model import FAST, Model
from pipeline.physics.sine_basis import from_sine_basis, sine_blocks

NOISE_M = 2e-6  # the laser's noise (docs/formats.md)


def ttbi(effects=()):
    return Model(
        paper.paper_case(),
        [
            "bridge_damping",
            ("ballast_coupling", {"kf_Pa": paper.KF_PA, "cf_Pas": paper.CF_PAS}),
            *effects,
        ],
    )


def test_sine_basis_equals_the_dense_eigen_decomposition():
    m = ttbi()
    system = m.system()
    fast = from_sine_basis(system)
    dense = ModalForm.from_state(*state_matrices(system))
    assert fast is not None
    # the dense QR eigen solver's round-off on the slowest modes, computed from a state matrix
    # of norm 2e10: up to 1.0e-9 of |lam| measured (7.6e-10 with two BLAS threads)
    np.testing.assert_allclose(np.sort_complex(fast.lam), np.sort_complex(dense.lam), rtol=1e-8)
    # the same response: run both through the solver machinery
    t = np.arange(0, 8, 1e-3)
    y_fast = m.simulate(t, {"base.t_entry_s": 0.5})[0]
    solver = ExactSolver(system, method="modal")
    solver.modal = dense
    m._solvers.clear()
    m._solvers[m.structure()] = solver
    y_dense = m.simulate(t, {"base.t_entry_s": 0.5})[0]
    # round-off of the dense form: its eigenvector matrix has a condition number near 1e6
    assert np.abs(y_fast - y_dense).max() < max(1e-8, dense.cond * 1e-15) * np.abs(y_dense).max()


@pytest.mark.parametrize(
    "effect", [("elastic_bearings", {}), ("rotational_restraint", {"k_theta_Nm_rad": 1e9})]
)
def test_supports_that_break_the_sine_basis_fall_back(effect):
    system = ttbi([effect]).system()
    assert sine_blocks(system) is None
    assert ExactSolver(system).method in ("modal", "expm")


def test_fast_truncation_error_is_a_small_fraction_of_the_noise():
    m = ttbi()
    t = np.arange(0, 10, 1e-3)
    v = {"base.t_entry_s": 0.5}
    exact = m.simulate(t, v)[0]
    errors = {}
    for f_max in (50.0, FAST[0], 1000.0):
        y = m.with_truncation((f_max, FAST[1])).simulate(t, v)[0]
        errors[f_max] = np.abs(y - exact).max()
    # FAST keeps the error under a fiftieth of the laser noise; a lower cut is worse
    assert errors[FAST[0]] < NOISE_M / 50
    assert errors[50.0] > errors[FAST[0]] >= errors[1000.0] * 0.5
    # the static correction is exact at zero frequency: a train at walking pace
    slow = paper.paper_case()
    m_slow = Model(slow.__class__(**{**slow.__dict__, "speed_m_s": 0.5}), ["bridge_damping"])
    t_slow = np.arange(0, 60, 0.05)
    static = m_slow.simulate_static(t_slow, {"base.t_entry_s": 1.0})[0]
    trunc = m_slow.with_truncation((5.0, 0.5)).simulate(t_slow, {"base.t_entry_s": 1.0})[0]
    assert np.abs(trunc - static).max() < 0.01 * np.abs(static).max()
