"""The exact solver's two forms, its classical-damping shortcut, and the defective fallback."""

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.assembly import Beam, StructureSpec, assemble
from pipeline.physics.fd import Grid
from pipeline.physics.lti import ExactSolver, simulate_ivp, state_matrices
from pipeline.physics.modal_form import ModalForm
from pipeline.physics.trains import nodal_loads, paper_train

GRID = Grid(paper.SPAN_M, 40)
FORCES = paper_train().lumped()
V = paper.SPEED_M_S
T = np.arange(0.0, 6.5, 1e-3)


def run(spec, method):
    solver = ExactSolver(assemble(spec), method)
    u = nodal_loads(FORCES, V, T, GRID.x_nodes)
    return solver, solver.run(u, 1e-3, solver.output_matrix(np.array([5.0, paper.MIDSPAN_M])))


@pytest.mark.parametrize(
    "spec",
    [
        StructureSpec(GRID, Beam(paper.MASS_KG_M, paper.EI_NM2)),
        StructureSpec(GRID, Beam(paper.MASS_KG_M, paper.EI_NM2), bridge_zeta=0.05),
        StructureSpec(GRID, Beam(paper.MASS_KG_M, paper.EI_NM2), bearing_compliance_m_N=1e-9),
        StructureSpec(
            GRID, Beam(paper.MASS_KG_M, paper.EI_NM2), paper.TRACK, paper.KF_PA, paper.CF_PAS, 0.02
        ),
    ],
    ids=["undamped", "rayleigh", "bearings", "ttbi"],
)
def test_modal_and_matrix_exponential_forms_agree(spec):
    _, modal = run(spec, "modal")
    _, expm = run(spec, "expm")
    assert np.abs(modal - expm).max() <= 1e-8 * np.abs(expm).max()


def test_classical_shortcut_equals_complex_eigen_decomposition():
    system = assemble(StructureSpec(GRID, Beam(paper.MASS_KG_M, paper.EI_NM2), bridge_zeta=0.3))
    real = ModalForm.from_system(system)
    assert real is not None
    full = ModalForm.from_state(*state_matrices(system))
    np.testing.assert_allclose(np.sort_complex(real.lam), np.sort_complex(full.lam), rtol=1e-9)


def test_critically_damped_modes_fall_back_to_the_matrix_exponential():
    grid = Grid(paper.SPAN_M, 10)  # coarse: the stiff Radau reference is what costs
    spec = StructureSpec(grid, Beam(paper.MASS_KG_M, paper.EI_NM2), bridge_zeta=1.0)
    solver = ExactSolver(assemble(spec), "auto")
    assert solver.method == "expm"
    c = solver.output_matrix(np.array([paper.MIDSPAN_M]))
    short = T[:1500]
    w = solver.run(nodal_loads(FORCES, V, short, grid.x_nodes), 1e-3, c)
    y, _ = simulate_ivp(
        assemble(spec),
        lambda t: nodal_loads(FORCES, V, [t], grid.x_nodes)[:, 0],
        short,
        c,
        method="Radau",
        rtol=1e-8,
        atol=1e-12,
    )
    assert np.abs(w[0] - y[0]).max() <= 1e-3 * np.abs(y).max()


def test_bad_arguments_are_named():
    system = assemble(StructureSpec(GRID, Beam(paper.MASS_KG_M, paper.EI_NM2)))
    with pytest.raises(ValueError, match="method must be"):
        ExactSolver(system, "tustin")
    with pytest.raises(ValueError, match="dt must be > 0"):
        ExactSolver(system).run(np.zeros((41, 3)), 0.0, np.zeros((1, 78)))
