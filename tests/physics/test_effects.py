"""The effect registry, one contract over every registered effect, and closed forms per effect."""

import math

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.effects import Effect, EffectError, get_effect, registered_effects
from pipeline.physics.modal_form import ModalForm
from pipeline.physics.model import Model

T = np.arange(-0.3, 6.8, 1e-3)
REQUIRED = {
    "bridge_damping",
    "ballast_coupling",
    "elastic_bearings",
    "axle_loads",
    "load_scale",
    "speed_error",
    "sensor_drift",
}
EFFECTS = [e for e in registered_effects() if not e.time_varying]


def paper_model(effects=(), dx_m=paper.DX_M):
    return Model(paper.paper_case(), list(effects), dx_m=dx_m)


@pytest.fixture(scope="module")
def base_record():
    return paper_model().simulate(T)


def test_the_required_library_is_registered():
    assert REQUIRED <= {e.name for e in registered_effects()}


@pytest.mark.parametrize("effect", EFFECTS, ids=lambda e: e.name)
def test_contract(effect: type[Effect], base_record):
    # declaration: bounds hold the default; neutral inside them or infinite
    for p in effect.params:
        assert p.bounds[0] <= p.default <= p.bounds[1]
        assert p.bounds[0] <= p.neutral <= p.bounds[1] or math.isinf(p.neutral)
    finite_neutral = all(math.isfinite(p.neutral) for p in effect.params)
    if effect.params and finite_neutral:
        neutral = paper_model([(effect, effect.neutrals())]).simulate(T)
        np.testing.assert_allclose(
            neutral, base_record, rtol=0, atol=1e-12 * np.abs(base_record).max()
        )
    at_default = paper_model([effect])
    assert at_default.system().is_symmetric()
    if not effect.params:
        moved = at_default.simulate(T)
        assert np.abs(moved - base_record).max() > 1e-6 * np.abs(base_record).max()
    # the response changes when a parameter moves from neutral to its farthest bound
    for p in effect.params:
        if math.isfinite(p.neutral):
            far = (
                p.bounds[1]
                if abs(p.bounds[1] - p.neutral) >= abs(p.bounds[0] - p.neutral)
                else p.bounds[0]
            )
            w = paper_model([(effect, {p.name: far})]).simulate(T)
            assert np.abs(w - base_record).max() > 1e-6 * np.abs(base_record).max(), p.name


def test_unknown_effect_lists_the_registered_ones():
    with pytest.raises(EffectError, match=r"unknown effect 'damping'.*bridge_damping"):
        get_effect("damping")


def test_out_of_bounds_names_parameter_range_and_value():
    with pytest.raises(
        EffectError, match=r"bridge_damping\.zeta: must be in the range \[0\.0, 1\.0\] 1; got 1\.5"
    ):
        paper_model([("bridge_damping", {"zeta": 1.5})])


def test_duplicate_and_requirement_errors():
    with pytest.raises(EffectError, match="appears twice"):
        paper_model(["load_scale", "load_scale"])
    case = paper.paper_case()
    no_track = type(case)(
        case.span_m, case.mass_kg_m, case.EI_Nm2, case.train, case.speed_m_s, case.x_out_m
    )
    with pytest.raises(EffectError, match=r"ballast_coupling.*\[bridge.track\]"):
        Model(no_track, ["ballast_coupling"])


def test_bridge_damping_sets_modes_one_and_three_exactly():
    model = paper_model([("bridge_damping", {"zeta": 0.03})])
    modal = ModalForm.from_system(model.system())
    order = np.argsort(np.abs(modal.lam))
    zetas = modal.damping_ratios()[order]
    assert zetas[0] == pytest.approx(0.03, rel=1e-9)
    assert zetas[2] == pytest.approx(0.03, rel=1e-9)
    assert zetas[1] < 0.03  # Rayleigh dips between the two anchors


def test_elastic_bearings_add_half_the_load_times_the_compliance():
    """Static: each support carries P/2 and settles P c / 2, the midspan by the same."""
    c = 1e-9
    t = np.array([40.0 / paper.SPEED_M_S])  # the front 40 m past the left support
    rigid = paper_model().simulate_static(t)
    soft = paper_model([("elastic_bearings", {"compliance_m_N": c})]).simulate_static(t)
    f = paper_model().load_case().forces
    pos = paper.SPEED_M_S * t[0] - f.offsets_m
    h = paper_model().grid.h
    assert not np.any((pos > -h) & (pos < 0) | (pos > paper.SPAN_M) & (pos < paper.SPAN_M + h))
    total = f.loads_N[(pos >= 0) & (pos <= paper.SPAN_M)].sum()
    # at midspan the settlement is the mean of the two support settlements: total c / 2
    assert (soft - rigid)[0, 0] == pytest.approx(-total * c / 2, rel=1e-9)
    f_rigid = natural_frequencies(paper_model().system(), 1)[0]
    f_soft = natural_frequencies(
        paper_model([("elastic_bearings", {"compliance_m_N": c})]).system(), 1
    )[0]
    assert f_soft < f_rigid


def test_rotational_restraint_tends_to_the_clamped_beam():
    """Midspan static deflection of a clamped beam under a central load: P L^3 / (192 EI)."""
    model = paper_model([("rotational_restraint", {"k_theta_Nm_rad": 1e11})], dx_m=0.25)
    system = model.system()
    grid = model.grid
    f = np.zeros(grid.n_intervals + 1)
    f[grid.n_intervals // 2] = -1e5
    w = (
        system.output_matrix(np.array([paper.MIDSPAN_M]))
        @ np.linalg.solve(system.K, system.load_matrix() @ f)
    )[0]
    EI = paper.EI_NM2 + paper.TRACK.EI_Nm2
    clamped = 1e5 * paper.SPAN_M**3 / (192 * EI)
    pinned = 1e5 * paper.SPAN_M**3 / (48 * EI)
    k_theta = 1e11
    # a spring k_theta at each end: the end moment is PL/8 * (kL / (kL + 2EI)); the midspan
    # deflection moves from pinned towards clamped by the same factor
    r = k_theta * paper.SPAN_M / (k_theta * paper.SPAN_M + 2 * EI)
    expected = pinned - r * (pinned - clamped)
    assert -w == pytest.approx(expected, rel=2e-3)


def test_load_scale_is_linear_and_speed_error_is_a_speed():
    base = paper_model()
    scaled = paper_model([("load_scale", {"scale": 1.3})]).simulate(T)
    np.testing.assert_allclose(scaled, 1.3 * base.simulate(T), rtol=1e-12, atol=1e-15)
    fast = paper_model([("speed_error", {"speed_factor": 1.05})]).simulate(T)
    case = paper.paper_case()
    direct = Model(
        type(case)(
            case.span_m,
            case.mass_kg_m,
            case.EI_Nm2,
            case.train,
            case.speed_m_s * 1.05,
            case.x_out_m,
            case.track,
        ),
        dx_m=paper.DX_M,
    )
    np.testing.assert_allclose(fast, direct.simulate(T), rtol=1e-12, atol=1e-15)


def test_sensor_drift_adds_a_line_and_the_base_offset_a_constant():
    p = {"drift_m_s": -3e-6}
    w = paper_model([("sensor_drift", p)]).simulate(T, {"base.offset_m": 2e-5})
    base = paper_model().simulate(T)
    np.testing.assert_allclose(w - base, (2e-5 + p["drift_m_s"] * T)[None, :], atol=1e-15)


def test_axle_loads_split_the_junction_peaks(base_record):
    axles = paper_model(["axle_loads"]).simulate(T)
    # same train weight: the same mean deflection over the passage within 1 %
    assert axles.mean() == pytest.approx(base_record.mean(), rel=0.01)
    assert np.abs(axles - base_record).max() > 0.1 * np.abs(base_record).max()


def test_unknown_weights_bring_load_scale_into_the_base():
    case = paper.paper_case()
    nominal = type(case.train)(case.train.vehicles, False, "nominal")
    model = Model(
        type(case)(
            case.span_m,
            case.mass_kg_m,
            case.EI_Nm2,
            nominal,
            case.speed_m_s,
            case.x_out_m,
            case.track,
        )
    )
    assert [e.name for e in model.effects] == ["load_scale"]
    assert "load_scale.scale" in {p.key for p in model.parameters if p.fit}
    assert [e.name for e in paper_model().effects] == []


def test_an_infinitely_damped_layer_is_rigid_not_silent(base_record):
    # neutral values lie outside the bounds, so they come as overrides (as a sensitivity at
    # neutral does): a finite stiffness with infinite damping is the rigid layer
    model = paper_model(["ballast_coupling"])
    w = model.simulate(T, {"ballast_coupling.cf_Pas": float("inf")})
    np.testing.assert_allclose(w, base_record, rtol=0, atol=1e-15)
