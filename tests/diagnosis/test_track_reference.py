"""The loop on the track reference set (issue 23's must-show; tests/track_reference: another
code's records, the rail continuous onto the approaches, real axles, non-Rayleigh damping,
a 1/f laser wander), run as a user runs it (tests/support/track_cases.py: ingest, modes and
beam updating where the campaign has ambient records, the loop from the tutorial's base model
with the structure's evidence).

The default suite runs one round: on the nothing-hidden record, after the real axles, what is
left is the continuous track itself, which ``held_track`` describes with the record's own
embankment.  ``-m slow`` runs the whole loop on every case.
"""

from __future__ import annotations

import pytest

from pipeline.calibration.fit import calibrate
from pipeline.diagnosis.diagnose import COMPLETE_RATIO, diagnose, effects_of
from pipeline.diagnosis.loop import version_from_text
from tests.support.reference_cases import HELD_RTOL, held_at_truth
from tests.support.track_cases import BASE_TOML, cases, open_case, run_loop

#: effects every case's record holds by construction (the real axles, the continuous track)
FORM = {"axle_loads", "held_track"}


def test_after_the_axles_the_continuous_track_explains_the_nothing_hidden_record(tmp_path):
    tc = open_case("none_s00", tmp_path / "store")
    version = version_from_text(BASE_TOML + "[effects.axle_loads]\n", tmp_path / "axles.toml")
    model = version.build(tc.case)
    cal = calibrate(model, tc.record, identify=False)
    assert cal.error > 3 * cal.noise_floor  # the lumped-rail model form, far above the noise
    d = diagnose(model, tc.record, cal, time_varying=False, workers=2)
    assert d.verdict == "held_track", d.reason
    refit = d.best_refit
    assert refit.error < COMPLETE_RATIO * refit.noise_floor
    physics = tc.truth["physics"]
    assert refit.values["held_track.embankment_Pa"] == pytest.approx(
        physics["embankment_ke_Pa"], rel=0.05
    )
    assert refit.values["base.EI_Nm2"] == pytest.approx(tc.truth["params"]["base.EI_Nm2"], rel=1e-2)


@pytest.mark.slow
@pytest.mark.parametrize("name", cases())
def test_the_loop_on_the_track_reference_set(name, tmp_path):
    tc = open_case(name, tmp_path / "store")
    rounds, _ = run_loop(tc, tmp_path, time_varying=True, max_rounds=5)
    found = {e for r in rounds for e in effects_of(r.diagnosis.verdict)}
    hidden = set(tc.hidden) - {"axle_loads"}
    assert hidden <= found, [r.diagnosis.verdict for r in rounds]
    assert found <= hidden | FORM, [r.diagnosis.verdict for r in rounds]
    last = rounds[-1].diagnosis
    assert last.verdict == "none", last.reason
    assert last.error < COMPLETE_RATIO * last.noise_floor
    truth = tc.true_values
    values = rounds[-1].calibration.values
    assert values["base.EI_Nm2"] == pytest.approx(truth["base.EI_Nm2"], rel=1e-2)
    if "elastic_bearings" in hidden:
        assert values["elastic_bearings.compliance_m_N"] == pytest.approx(
            truth["elastic_bearings.compliance_m_N"], rel=0.1
        )
    # the search reached its optimum: no parameter held at its true value does better
    held = held_at_truth(rounds[-1].model, tc, rounds[-1].calibration)
    last_error = rounds[-1].calibration.error
    assert all(last_error <= e * (1 + HELD_RTOL) for e in held.values()), (last_error, held)
