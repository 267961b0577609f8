"""Hidden-effect tests (issue 6's must-show): passages made by pipeline/synth on a grid four
times finer than the fit's, with the lasers' noise, fitted from the base model. For each effect
hidden alone the verdict names it; adding it and calibrating brings the error within 1.5x the
noise floor and recovers its parameter within 3 reported standard deviations."""

import pytest

from tests.support.hidden import loop, passage_with, record_for

# (hidden effect, its settings, the parameter to recover, speed factor); the base has no
# damping, so except for bridge_damping itself the truth has none either
CASES = [
    ("bridge_damping", {"zeta": 0.02}, "zeta", 1.0),
    ("axle_loads", {}, None, 1.0),
    ("speed_error", {}, "speed_factor", 1.03),
    ("sensor_drift", {"drift_m_s": 2e-6}, "drift_m_s", 1.0),
]
SLOW = [
    ("train_mass", {"mass_fraction": 0.5}, "mass_fraction", 1.0),
    ("vehicle_suspension", {"sprung_fraction": 0.8, "body_freq_Hz": 1.5}, "sprung_fraction", 1.0),
]


def check(name, settings, param, factor):
    hidden = [] if name == "speed_error" else [(name, settings)]
    passage = passage_with(hidden, speed_factor=factor)
    rec = record_for(passage, seed=11)
    rounds = loop(passage, rec, rounds=2)
    first = rounds[0].diagnosis
    assert first.verdict == name, [(c.effect, c.p_value, c.refit_error) for c in first.candidates]
    final = rounds[1].calibration
    assert final.error < 1.5 * final.noise_floor
    if param:
        key = f"{name}.{param}"
        truth = factor if name == "speed_error" else settings[param]
        assert abs(final.values[key] - truth) < 3 * final.std[key], (final.values[key], truth)


@pytest.mark.slow
@pytest.mark.parametrize("name,settings,param,factor", CASES, ids=[c[0] for c in CASES])
def test_hidden_effect_is_found_and_recovered(name, settings, param, factor):
    check(name, settings, param, factor)


@pytest.mark.slow
def test_hidden_elastic_bearings():
    check("elastic_bearings", {"compliance_m_N": 2e-10}, "compliance_m_N", 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("name,settings,param,factor", SLOW, ids=[c[0] for c in SLOW])
def test_hidden_time_varying_effect_is_found_and_recovered(name, settings, param, factor):
    check(name, settings, param, factor)
