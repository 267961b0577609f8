"""The ghost-node operator: stencil, exact eigenpairs, second-order convergence."""

import numpy as np
import pytest
import scipy.linalg

from pipeline.physics.assembly import Beam, StructureSpec, assemble, natural_frequencies
from pipeline.physics.closed_forms import beam_frequency_hz, two_beam_frequencies_hz
from pipeline.physics.fd import Grid, bending_stiffness, d4_eigenvalues, d4_pinned
from pipeline.physics.paper import CF_PAS, EI_NM2, KF_PA, MASS_KG_M, SPAN_M, TRACK

EPS = np.finfo(float).eps


def test_stencil_rows():
    d4 = d4_pinned(10, 1.0)
    np.testing.assert_array_equal(d4[0, :3], [5, -4, 1])
    np.testing.assert_array_equal(d4[4, 2:7], [1, -4, 6, -4, 1])
    np.testing.assert_array_equal(d4[-1, -3:], [1, -4, 5])
    np.testing.assert_array_equal(d4, d4.T)


def test_eigenpairs_are_sines():
    n_int, h = 40, SPAN_M / 40
    d4 = d4_pinned(n_int, h)
    x = Grid(SPAN_M, n_int).x_interior
    for n in (1, 2, 3, 17):
        phi = np.sin(n * np.pi * x / SPAN_M)
        lam = d4_eigenvalues(n_int, h, n)
        residual = np.abs(d4 @ phi - lam * phi).max()
        assert residual <= 100 * EPS * np.abs(d4).max()


@pytest.mark.parametrize("mode", [1, 2, 3])
def test_frequencies_converge_at_second_order(mode):
    exact = beam_frequency_hz(mode, SPAN_M, EI_NM2, MASS_KG_M)
    errors = []
    for n_int in (20, 40, 80, 160):
        system = assemble(StructureSpec(Grid(SPAN_M, n_int), Beam(MASS_KG_M, EI_NM2)))
        f = natural_frequencies(system, 3)[mode - 1]
        t = mode * np.pi / (2 * n_int)
        # exactly (sin t / t)^2 times the beam's, to eigh's round-off: a few eps of the largest
        # eigenvalue, (2N / n pi)^4 times this one's
        round_off = 100 * EPS * (2 * n_int / (mode * np.pi)) ** 4
        assert f == pytest.approx(exact * (np.sin(t) / t) ** 2, rel=round_off)
        errors.append(abs(f - exact) / exact)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 2.0, atol=0.02)
    if mode == 1:  # the closed form: N = 40 gives -5.1e-4
        assert errors[1] == pytest.approx(5.1e-4, abs=0.05e-4)


def test_two_beam_frequencies_match_closed_form_to_round_off():
    n_int = 40
    grid = Grid(SPAN_M, n_int)
    system = assemble(StructureSpec(grid, Beam(MASS_KG_M, EI_NM2), TRACK, KF_PA, CF_PAS))
    w2 = scipy.linalg.eigh(system.K, system.M, eigvals_only=True)
    f = np.sqrt(w2) / (2 * np.pi)
    expected = []
    for n in range(1, n_int):
        kappa = d4_eigenvalues(n_int, grid.h, n)
        expected.extend(
            two_beam_frequencies_hz(kappa, TRACK.mass_kg_m, TRACK.EI_Nm2, MASS_KG_M, EI_NM2, KF_PA)
        )
    expected = np.sort(expected)
    # eigh's absolute error in w^2 is a few eps times the largest eigenvalue
    tol = 100 * EPS * w2.max() / (2 * (2 * np.pi) ** 2 * expected)
    assert np.all(np.abs(f - expected) <= np.maximum(tol * expected, 1e-12 * expected))
    in_phase_1 = expected[0]
    assert in_phase_1 == pytest.approx(8.6027, abs=5e-5)  # the closed form, N = 40 kappa
    out_of_phase_1 = two_beam_frequencies_hz(
        d4_eigenvalues(n_int, grid.h, 1), TRACK.mass_kg_m, TRACK.EI_Nm2, MASS_KG_M, EI_NM2, KF_PA
    )[1]
    assert out_of_phase_1 == pytest.approx(788, rel=2e-3)


def test_energy_stiffness_pinned_equals_ghost_node_operator():
    grid = Grid(SPAN_M, 30)
    k = bending_stiffness(grid, EI_NM2)
    expected = EI_NM2 * grid.h * d4_pinned(30, grid.h)
    np.testing.assert_allclose(k, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_rotational_restraint_tends_to_the_clamped_stencil():
    grid = Grid(10.0, 20)
    first_rows = []
    for k_theta in (0.0, 1e2, 1e4, 1e6):
        k = bending_stiffness(grid, 1.0, k_theta_Nm_rad=k_theta) * grid.h**3
        first_rows.append(k[0, 0])
    assert first_rows[0] == pytest.approx(5.0)
    assert first_rows[-1] == pytest.approx(7.0, abs=1e-4)
    assert np.all(np.diff(first_rows) > 0)


def test_free_supports_have_two_rigid_body_modes():
    grid = Grid(SPAN_M, 20)
    k = bending_stiffness(grid, EI_NM2, free_supports=True)
    x = grid.x_nodes
    for rigid in (np.ones_like(x), x):
        assert np.abs(k @ rigid).max() <= 1e-9 * np.abs(k).max() * np.abs(rigid).max()
    assert np.sum(np.linalg.eigvalsh(k) < 1e-9 * np.abs(k).max()) == 2


def test_grid_takes_nearest_whole_number_of_intervals():
    grid = Grid.from_dx(SPAN_M, 0.5)
    assert grid.n_intervals == 40
    assert grid.h == pytest.approx(0.49625)
    with pytest.raises(ValueError, match="dx_m must be > 0"):
        Grid.from_dx(SPAN_M, 0.0)
