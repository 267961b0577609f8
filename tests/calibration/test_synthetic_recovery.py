"""Calibration on synthetic passages with known parameters (issue 5's must-show): over ten noise
seeds every identifiable parameter lands within 3 reported standard deviations of the truth, the
reported deviation is within a factor 2 of the spread across seeds, and the ballast layer's
k_f and c_f are reported non-identifiable with the paper's track.  The default suite fits two
of the seeds (the ten, and the spread, are slow: 140 s)."""

import functools

import numpy as np
import pytest

from pipeline.calibration.fit import calibrate
from pipeline.synth.campaign import PassageSpec
from tests.support.synthetic import SPEC, fit_model, noisy_record, truth_passage

SEEDS = range(10)
FAST_SEEDS = range(2)
TRUE = {
    "bridge_damping.zeta": 0.03,
    "speed_error.speed_factor": 1.04,
    "load_scale.scale": 0.93,
    "sensor_drift.drift_m_s": -1.5e-6,
}
PASSAGE = PassageSpec(
    "P1",
    110.0,
    effects=(
        ("bridge_damping", {"zeta": TRUE["bridge_damping.zeta"]}),
        ("sensor_drift", {"drift_m_s": TRUE["sensor_drift.drift_m_s"]}),
        ("load_scale", {"scale": TRUE["load_scale.scale"]}),
    ),
    true_speed_factor=TRUE["speed_error.speed_factor"],
)
EFFECTS = ["bridge_damping", "speed_error", "sensor_drift", "load_scale"]


@functools.cache
def truth():
    return truth_passage(PASSAGE)


@functools.cache
def fit_seed(seed: int):
    t, w = truth()
    rec, d = noisy_record(t, w, seed)
    cal = calibrate(fit_model(PASSAGE, EFFECTS, rec), rec, seed=seed, identify=seed == 0)
    # the record's zero is the median of the quiet part: the base's offset is what it removed
    baseline = np.mean([np.median(x[rec.quiet]) / 1e3 - 25e-3 for x in d])
    values = dict(TRUE, **{"base.EI_Nm2": SPEC.EI_Nm2, "base.t_entry_s": PASSAGE.lead_s})
    values["base.offset_m"] = -baseline
    return cal, values


def within_three_sigma(fits):
    for cal, truth in fits:
        assert cal.error < 1.5 * cal.noise_floor
        for k, v in truth.items():
            assert abs(cal.values[k] - v) < 3 * cal.std[k], (k, cal.values[k], v, cal.std[k])


def test_every_parameter_within_three_reported_sigma():
    within_three_sigma([fit_seed(s) for s in FAST_SEEDS])


@pytest.mark.slow
def test_every_parameter_within_three_reported_sigma_over_ten_seeds():
    within_three_sigma([fit_seed(s) for s in SEEDS])


@pytest.mark.slow
def test_reported_sigma_matches_the_spread_across_seeds():
    fits = [fit_seed(s) for s in SEEDS]
    for k in fits[0][1]:
        errors = np.array([cal.values[k] - truth[k] for cal, truth in fits])
        spread = np.std(errors, ddof=1)
        reported = np.sqrt(np.mean([cal.std[k] ** 2 for cal, _ in fits]))
        assert 0.5 < reported / spread < 2.0, (k, reported, spread)


def test_identifiable_parameters_are_reported_so():
    cal = fit_seed(0)[0]
    assert {k: v.verdict for k, v in cal.verdicts.items()} == {
        k: "identifiable" for k in cal.fitted
    }


def test_ballast_layer_is_not_identifiable_with_the_papers_track():
    passage = PassageSpec(
        "P1",
        110.0,
        effects=(
            ("bridge_damping", {"zeta": 0.02}),
            ("ballast_coupling", {"kf_Pa": 490.49e6, "cf_Pas": 14.5e6}),
        ),
    )
    t, w = truth_passage(passage)
    rec, _ = noisy_record(t, w, 0)
    model = fit_model(passage, ["bridge_damping", "ballast_coupling"], rec)
    cal = calibrate(model, rec)
    verdicts = {k: v.verdict for k, v in cal.verdicts.items()}
    assert verdicts["ballast_coupling.kf_Pa"] == "non-identifiable"
    assert verdicts["ballast_coupling.cf_Pas"] == "non-identifiable"
    for k in ("base.EI_Nm2", "base.t_entry_s", "bridge_damping.zeta"):
        assert verdicts[k] == "identifiable", cal.verdicts[k].reason
    assert abs(cal.values["bridge_damping.zeta"] - 0.02) < 3 * cal.std["bridge_damping.zeta"]
    assert cal.error < 1.5 * cal.noise_floor
    assert SPEC.track is not None


def test_unknown_weights_calibrate_with_load_scale_and_say_so():
    passage = PassageSpec(
        "P3",
        80.0,
        train="freight-unknown",
        effects=(("bridge_damping", {"zeta": 0.02}), ("load_scale", {"scale": 1.12})),
    )
    t, w = truth_passage(passage)
    rec, _ = noisy_record(t, w, 3)
    cal = calibrate(fit_model(passage, ["bridge_damping"], rec), rec, identify=False)
    assert "load_scale.scale" in cal.fitted
    assert any("weights_known = false" in n and "load_scale" in n for n in cal.notes)
    assert abs(cal.values["load_scale.scale"] - 1.12) < 3 * cal.std["load_scale.scale"]
    assert cal.error < 1.5 * cal.noise_floor
