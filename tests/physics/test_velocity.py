"""Velocity study: resonance of equally spaced forces and the cancellation speeds."""

import numpy as np
import pytest
import scipy.linalg

from pipeline.physics.assembly import Beam, StructureSpec, assemble, natural_frequencies
from pipeline.physics.closed_forms import (
    cancellation_speeds,
    free_vibration_amplitude_mode1,
    resonance_speeds,
)
from pipeline.physics.fd import Grid
from pipeline.physics.lti import ExactSolver
from pipeline.physics.model import BridgeCase, Model, default_dx
from pipeline.physics.paper import EI_NM2, MASS_KG_M, SPAN_M, paper_case
from pipeline.physics.trains import Train, Vehicle, clearing_time_s, equal_forces, nodal_loads
from pipeline.physics.velocity import velocity_study

D = 22.0
N_FORCES = 10
FORCES = equal_forces(N_FORCES, D, 100e3)


@pytest.fixture(scope="module")
def bare():
    grid = Grid.from_dx(SPAN_M, default_dx(SPAN_M))
    system = assemble(StructureSpec(grid, Beam(MASS_KG_M, EI_NM2)))
    _, phi = scipy.linalg.eigh(system.K, system.M)
    mode1 = np.hstack([phi[:, 0] @ system.M, np.zeros(system.n_dofs)])[None, :]
    return grid, ExactSolver(system), mode1, float(natural_frequencies(system, 1)[0])


def mode1_free_amplitude(bare, forces, v):
    grid, solver, mode1, f1 = bare
    dt = min(1e-3, grid.h / (2 * v))
    t_clear = clearing_time_s(forces, v, SPAN_M)
    t = np.arange(0.0, t_clear + 5 / f1, dt)
    q = solver.run(nodal_loads(forces, v, t, grid.x_nodes), dt, mode1)[0]
    return np.abs(q[t > t_clear + grid.h / v]).max()


def test_largest_daf_sits_at_the_first_resonance_speed():
    car = Vehicle("car", D, (0.0,), (100e3,))
    train = Train((car,) * (N_FORCES - 1) + (Vehicle("last", D, (0.0, D), (100e3, 100e3)),))
    case = BridgeCase(SPAN_M, MASS_KG_M, EI_NM2, train, 30.0, (SPAN_M / 2,))
    model = Model(case, ["axle_loads"])
    study = velocity_study(model, zetas=(0.0, 0.02), speeds_kmh=np.arange(5.0, 1500.1, 5.0))
    v1 = resonance_speeds(study.f1_Hz, D, 1) * 3.6
    for curve in study.curves:
        at = curve.speed_kmh[int(np.argmax(curve.daf))]
        assert at == pytest.approx(v1, rel=0.03)
        np.testing.assert_allclose(curve.alpha, curve.speed_kmh / 3.6 / (D * study.f1_Hz))
    undamped, damped = study.curves
    assert damped.daf.max() < undamped.daf.max()


@pytest.mark.parametrize("k", [2, 3, 4, 5, 6])
def test_cancellation_speeds_leave_no_first_mode_free_vibration(bare, k):
    f1 = bare[3]
    v_k = float(cancellation_speeds(f1, SPAN_M, k))
    v_res = resonance_speeds(f1, D, np.arange(1, 20))
    v_i = float(v_res[np.argmin(np.abs(v_res - v_k))])
    assert mode1_free_amplitude(bare, FORCES, v_k) < 0.05 * mode1_free_amplitude(bare, FORCES, v_i)


def test_alpha_f_one_is_not_a_cancellation_speed(bare):
    """The closed forms list 341.8 m/s (k = 1, alpha_F = 1) with the others, but there the
    formula is 0/0 and its limit pi delta1 / 2 is no cancellation; the solver agrees."""
    f1 = bare[3]
    one = equal_forces(1, D, 100e3)
    delta1 = 2 * 100e3 * SPAN_M**3 / (np.pi**4 * EI_NM2)
    # the mass-normalised mode-1 coordinate is sqrt(m L / 2) times the amplitude of sin(pi x/L)
    scale = np.sqrt(MASS_KG_M * SPAN_M / 2)
    amp = mode1_free_amplitude(bare, one, float(cancellation_speeds(f1, SPAN_M, 1)))
    assert amp / scale == pytest.approx(np.pi * delta1 / 2, rel=0.01)
    # and a single force's free amplitude follows the closed form away from alpha_F = 1
    for alpha_f in (0.3, 0.55, 1.5):
        v = alpha_f * 2 * f1 * SPAN_M
        expected = free_vibration_amplitude_mode1(alpha_f, 100e3, SPAN_M, EI_NM2)
        assert mode1_free_amplitude(bare, one, v) / scale == pytest.approx(expected, rel=0.01)


def test_paper_case_study_has_the_json_shape():
    study = velocity_study(Model(paper_case()), zetas=(0.02,), speeds_kmh=[50.0, 110.0, 300.0])
    d = study.as_dict()
    assert set(d) >= {"f1_Hz", "L_v_m", "curves"}
    assert d["L_v_m"] == 22.0
    assert set(d["curves"][0]) >= {"zeta", "speed_kmh", "alpha", "daf"}
    assert all(a >= 0.99 for a in d["curves"][0]["daf"])
