"""The loop beyond one effect: two hidden effects are found one after the other with the error
falling at each step; an effect outside the library ends in ``unexplained`` (never a false
``none``); with nothing hidden the verdict is ``none`` (the 40-seed false-alarm study is slow)."""

import itertools
from dataclasses import dataclass

import numpy as np
import pytest

from pipeline.calibration.fit import calibrate
from pipeline.diagnosis import diagnose
from pipeline.diagnosis.diagnose import COMPLETE_RATIO, effects_of
from pipeline.physics.effects import Effect, Param
from pipeline.physics.model import BridgeCase, Model, default_dx
from pipeline.physics.trains import Train
from pipeline.synth.campaign import TRAIN_TABLES
from tests.support.hidden import loop, passage_with, record_for
from tests.support.synthetic import SPEC, fit_model, noisy_record


@pytest.mark.slow
def test_two_hidden_effects_are_found_in_turn_and_the_error_falls():
    passage = passage_with(
        [
            ("bridge_damping", {"zeta": 0.02}),
            ("sensor_drift", {"drift_m_s": 2e-6}),
        ],
        speed_factor=1.03,
    )
    rec = record_for(passage, seed=5)
    rounds = loop(passage, rec, start_effects=["bridge_damping"], rounds=3)
    verdicts = [r.diagnosis.verdict for r in rounds]
    found = {e for v in verdicts[:-1] for e in effects_of(v)}
    assert found == {"speed_error", "sensor_drift"}, verdicts
    assert verdicts[-1] == "none"
    errors = [r.calibration.error for r in rounds]
    assert all(a > b for a, b in itertools.pairwise(errors)), errors
    assert errors[-1] < COMPLETE_RATIO * rounds[-1].calibration.noise_floor


@dataclass(frozen=True)
class GapSupport(Effect):
    """Outside the library (not registered): a support that bears only after a gap closes,
    so the deflection beyond the gap grows at a fraction of the rate."""

    name = "gap_support_test"
    category = "structure"
    params = (
        Param("gap_m", "m", 0.7e-3, (0.0, 1e-2), 1e-2, "gap"),
        Param("rate", "1", 0.5, (0.0, 1.0), 1.0, "deflection rate once it bears"),
    )

    def output(self, t_s, w_m, p):
        g = p["gap_m"]
        return np.where(w_m < -g, -g + (w_m + g) * p["rate"], w_m)


@pytest.mark.slow
def test_an_effect_outside_the_library_ends_unexplained_never_none():
    train = Train.from_manifest("regional-2L7C", TRAIN_TABLES["regional-2L7C"])
    case = BridgeCase(
        SPEC.span_m, SPEC.mass_kg_m, SPEC.EI_Nm2, train, 110 / 3.6, (SPEC.span_m / 2,), SPEC.track
    )
    truth = Model(
        case, [("bridge_damping", {"zeta": 0.02}), GapSupport], dx_m=default_dx(SPEC.span_m) / 4
    )
    t = np.arange(0, 12.0, 1e-3)
    w = truth.simulate(t, {"base.t_entry_s": 3.0})[0]
    rec, _ = noisy_record(t, w, 2)
    passage = passage_with([("bridge_damping", {"zeta": 0.02})])
    rounds = loop(passage, rec, start_effects=["bridge_damping"], rounds=3)
    for r in rounds:
        if r.diagnosis.verdict == "none":
            assert r.calibration.error < COMPLETE_RATIO * r.calibration.noise_floor
    last = rounds[-1].diagnosis
    assert last.verdict == "unexplained", [r.diagnosis.verdict for r in rounds]
    assert len(rounds) <= 3
    worst = max(last.windows, key=lambda x: x.error)
    assert worst.name.startswith("transit") and "window" in last.reason


def false_alarm_verdicts(seeds):
    passage = passage_with([("bridge_damping", {"zeta": 0.02})])
    out = []
    for seed in seeds:
        rec = record_for(passage, seed=seed)
        model = fit_model(passage, ["bridge_damping"], rec)
        cal = calibrate(model, rec, identify=False, seed=seed)
        out.append(diagnose(model, rec, cal).verdict)
    return out


def test_nothing_hidden_gives_none():
    assert false_alarm_verdicts([101]) == ["none"]


@pytest.mark.slow
def test_false_alarm_rate_over_40_seeds():
    verdicts = false_alarm_verdicts(range(40))
    alarms = [v for v in verdicts if v != "none"]
    # the measured rate, for docs/diagnosis.md (shown with pytest -s)
    print(f"false alarms: {len(alarms)} of 40 ({alarms})")
    assert len(alarms) <= 2, verdicts
