"""The loop on records our simulator did not make (issue 13's must-show).

Every passage here was made by tests/reference/ (a Hermite finite-element model of the bridge
and the rail on the paper's Kelvin layer, Newmark-integrated, with moving masses and sprung
bodies of its own; laser noise white plus a slow Ornstein-Uhlenbeck wander, quantized to the
1420's codes) and is read through the field readers from tests/reference/data.  The loop is
the product's (:func:`pipeline.diagnosis.loop.diagnose_until_done`) from the base model.  Every
calibration is checked against the same model with one parameter held at its true value: a
search that reaches its optimum is never worse.

The default suite runs four cases here (a minute or so each on 2 cores): three without the
time-stepping candidates, the drift record with them; ``-m slow`` runs every case with the full
library; the pair round of ``three`` is in test_reference_pair.py.
"""

from __future__ import annotations

import math

import pytest

from pipeline.diagnosis.diagnose import (
    COMPLETE_RATIO,
    LINEAR_MARGIN,
    PRACTICAL_FLOORS,
    effects_of,
    explained_floors,
)
from pipeline.physics.effects import get_effect
from tests.support.reference_cases import HELD_RTOL, held_at_truth, load_case, run_loop

#: case -> the effect hidden in it
SINGLE = {
    "damping_2": "bridge_damping",
    "damping_6": "bridge_damping",
    "axle_loads": "axle_loads",
    "bearings_5e9": "elastic_bearings",
    "speed_high_4": "speed_error",
    "speed_low_3": "speed_error",
    "drift": "sensor_drift",
    "train_mass": "train_mass",
    "sprung": "vehicle_suspension",
}
#: the default suite's cases without the time-stepping candidates (``drift`` runs with them)
FAST = ["damping_2", "speed_low_3"]
NONE_SEEDS = [f"none_s{k:02d}" for k in range(20)]


def verdicts(rounds) -> list[str]:
    return [r.diagnosis.verdict for r in rounds]


def found(rounds) -> set[str]:
    """Every effect the verdicts named (a pair verdict names two)."""
    return {e for r in rounds for e in effects_of(r.diagnosis.verdict)}


def assert_reaches_its_optimum(rc, rnd) -> None:
    """The calibration is no worse than with any one parameter held at its true value."""
    held = held_at_truth(rnd.model, rc, rnd.calibration)
    worse = {k: e for k, e in held.items() if rnd.calibration.error > e * (1 + HELD_RTOL)}
    assert not worse, (rnd.calibration.error, worse)


def check_single(name: str, tmp_path, time_varying: bool) -> None:
    rc = load_case(name)
    rounds = run_loop(rc, tmp_path, time_varying=time_varying, max_rounds=2)
    assert verdicts(rounds)[:2] == [SINGLE[name], "none"], [
        (r.diagnosis.verdict, r.diagnosis.reason) for r in rounds
    ]
    final = rounds[1].calibration
    assert final.error <= COMPLETE_RATIO * final.noise_floor
    assert_reaches_its_optimum(rc, rounds[1])


@pytest.mark.parametrize("name", FAST)
def test_hidden_effect_found_on_a_reference_record(name, tmp_path):
    check_single(name, tmp_path, time_varying=False)


def test_time_stepping_refit_skipped_when_a_time_invariant_effect_explains(tmp_path):
    """The drift record with the full library: `sensor_drift` reaches the noise, so the
    time-stepping candidates are scanned but not refitted (each refit costs a minute), and the
    loop ends as without them."""
    rc = load_case("drift")
    rounds = run_loop(rc, tmp_path, max_rounds=2)
    assert verdicts(rounds) == ["sensor_drift", "none"], rounds[-1].diagnosis.reason
    varying = [c for c in rounds[0].diagnosis.candidates if get_effect(c.effect).time_varying]
    assert {c.effect for c in varying} == {"train_mass", "vehicle_suspension"}
    assert all(math.isnan(c.refit_error) for c in varying), [c.as_json() for c in varying]
    final = rounds[1].calibration
    assert final.error <= COMPLETE_RATIO * final.noise_floor
    assert_reaches_its_optimum(rc, rounds[1])


def test_nothing_hidden_in_a_reference_record_gives_none(tmp_path):
    rc = load_case("none_s00")
    rounds = run_loop(rc, tmp_path, time_varying=False)
    assert verdicts(rounds) == ["none"], rounds[0].diagnosis.reason
    assert_reaches_its_optimum(rc, rounds[0])
    # near the noise only candidates whose linearised step could pass the practical rule are
    # refitted (on a time-stepping parent each refit costs a minute)
    cal = rounds[0].calibration
    for c in rounds[0].diagnosis.candidates:
        if math.isfinite(c.refit_error):
            gain = explained_floors(cal.error, c.expected_error, cal.noise_floor)
            assert gain >= LINEAR_MARGIN * PRACTICAL_FLOORS, c.as_json()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SINGLE))
def test_each_hidden_effect_full_library(name, tmp_path):
    check_single(name, tmp_path, time_varying=True)


@pytest.mark.slow
def test_nothing_hidden_over_twenty_seeds(tmp_path):
    found = {}
    for name in NONE_SEEDS:
        rounds = run_loop(load_case(name), tmp_path / name, max_rounds=1)
        found[name] = rounds[0].diagnosis.verdict
    print("nothing hidden, verdicts:", found)
    assert sum(v == "none" for v in found.values()) >= 19, found


@pytest.mark.slow
def test_support_gap_ends_unexplained_never_none(tmp_path):
    rounds = run_loop(load_case("gap"), tmp_path, max_rounds=3)
    for r in rounds:
        if r.diagnosis.verdict == "none":
            assert r.calibration.error <= COMPLETE_RATIO * r.calibration.noise_floor
    assert "unexplained" in verdicts(rounds)[:2], verdicts(rounds)


@pytest.mark.slow
def test_three_hidden_found_in_turn(tmp_path):
    """Axles first; then damping and bearings, which only together explain the record (a pair
    verdict, docs/diagnosis.md); then ``none``."""
    rc = load_case("three")
    rounds = run_loop(rc, tmp_path, max_rounds=4)
    v = verdicts(rounds)
    assert found(rounds) == {"axle_loads", "bridge_damping", "elastic_bearings"}, v
    assert v[-1] == "none", v
    final = rounds[-1].calibration
    assert final.error <= COMPLETE_RATIO * final.noise_floor
    assert_reaches_its_optimum(rc, rounds[-1])


@pytest.mark.slow
def test_damping_and_speed_from_the_bare_base(tmp_path):
    rc = load_case("damping_speed")
    rounds = run_loop(rc, tmp_path, max_rounds=3)
    v = verdicts(rounds)
    assert found(rounds) == {"bridge_damping", "speed_error"}, v
    assert v[-1] == "none", v
    assert_reaches_its_optimum(rc, rounds[-1])
