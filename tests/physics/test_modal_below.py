"""The modes below a frequency without the full eigensolution (pipeline/physics/modal_below.py):
the truncated solver's response is the full modal form's with every mode above ``f_max``
static, to the eigensolver's accuracy."""

import numpy as np
import pytest

import pipeline.physics.lti as lti
from pipeline.physics import paper
from pipeline.physics.lti import ExactSolver, state_matrices
from pipeline.physics.modal_below import MIN_STATES, modes_below
from pipeline.physics.model import FAST, Model

HELD = [
    ("elastic_bearings", {"compliance_m_N": 2e-10}),
    ("held_track", {"embankment_Pa": 1e8, "embankment_Pas": 2e5}),
]
T = np.arange(-0.3, 3.0, 1e-3)


def held_model(extra=()) -> Model:
    return Model(paper.paper_case(), ["axle_loads", *HELD, *extra])


def test_the_held_system_takes_the_partial_form_under_the_truncated_solver():
    system = held_model().system()
    assert 2 * system.n_dofs >= MIN_STATES
    solver = ExactSolver(system, f_max_Hz=FAST[0], gain_rtol=FAST[1])
    assert solver.modal.residual is not None
    # every mode up to f_max is in it, and fewer than half of all (one per degree of freedom
    # for the underdamped, two for the overdamped)
    assert np.abs(solver.modal.lam).max() > 2 * np.pi * FAST[0]
    assert len(solver.modal.lam) < system.n_dofs / 2
    # the untruncated solver keeps the dense eigensolution
    assert ExactSolver(system).modal.residual is None


@pytest.mark.parametrize("extra", [(), ("bridge_damping",)])
def test_the_partial_form_gives_the_dense_forms_truncated_response(extra, monkeypatch):
    model = held_model(extra).with_truncation(FAST)
    partial = model.simulate(T)[0]
    monkeypatch.setattr(lti, "modes_below", lambda *a: None)
    dense = model.with_truncation(FAST).simulate(T)[0]
    # measured 3e-12 m against a peak of about 1 mm: the eigensolver's rounding
    assert np.abs(partial - dense).max() <= 1e-9 * np.abs(dense).max()


def test_the_static_remainder_is_exact_at_zero_frequency():
    system = held_model(("bridge_damping",)).system()
    a, g = state_matrices(system)
    form = modes_below(system, a, g, FAST[0])
    full_static = np.linalg.solve(system.K, system.load_matrix())
    kept = (form.weight[None, :] * form.v / form.lam[None, :]) @ form.b
    static = -kept.real + form.residual
    np.testing.assert_allclose(
        static[: system.n_dofs], full_static, atol=1e-9 * np.abs(full_static).max()
    )


def test_a_small_system_keeps_the_dense_form():
    system = Model(paper.paper_case(), ["bridge_damping"]).system()
    a, g = state_matrices(system)
    assert modes_below(system, a, g, FAST[0]) is None


def test_dependent_vectors_fall_back_to_the_dense_form(monkeypatch):
    """Vectors that are not independent make ``Z^T B Z`` exactly singular (met in a
    calibration's global search on the held track with damping; here a null vector beside the
    modes): no partial form, and the solver's response is the dense form's (a nearly singular
    one is caught by the form's condition number, ``ModalForm.cond``)."""
    import pipeline.physics.modal_below as mb

    found = mb._smallest

    def twice(*args):
        lam, z = found(*args)
        first = np.flatnonzero(lam.imag > 0)[:1]  # one that is kept as its pair's half
        return np.r_[lam, lam[first]], np.hstack([z, np.zeros_like(z[:, first])])

    monkeypatch.setattr(mb, "_smallest", twice)
    system = held_model().system()
    a, g = state_matrices(system)
    assert modes_below(system, a, g, FAST[0]) is None
    model = held_model().with_truncation(FAST)
    fallback = model.simulate(T)[0]
    monkeypatch.setattr(lti, "modes_below", lambda *a: None)
    dense = model.with_truncation(FAST).simulate(T)[0]
    np.testing.assert_array_equal(fallback, dense)
