"""A pair verdict on an independent record (tests/reference/data/three: bogie axles, 4 %
damping and bearings of 1e10 N/m, made by the reference FE code).  With the axles in the model,
neither damping nor the bearings alone explains the record (damping alone goes to an
implausible 80 %, the bearings alone stay masked by the undamped ringing) and a load spread
stands in; the pair search of pipeline/diagnosis/diagnose.py finds the two together, and the
next round ends ``none``.  The slow test_reference_loop.py::test_three_hidden_found_in_turn runs
the whole loop from the bare base with the full library."""

from __future__ import annotations

from pipeline.diagnosis.diagnose import COMPLETE_RATIO
from tests.diagnosis.test_reference_loop import assert_reaches_its_optimum, verdicts
from tests.support.reference_cases import load_case, run_loop


def test_damping_and_bearings_found_together(tmp_path):
    rc = load_case("three")
    rounds = run_loop(rc, tmp_path, ("axle_loads",), max_rounds=2, time_varying=False)
    assert verdicts(rounds) == ["bridge_damping+elastic_bearings", "none"], [
        r.diagnosis.reason for r in rounds
    ]
    first = rounds[0].diagnosis
    singles = [
        c for c in first.candidates if "+" not in c.effect and c.refit_error == c.refit_error
    ]
    assert min(c.refit_error for c in singles) > COMPLETE_RATIO * first.noise_floor
    final = rounds[1].calibration
    assert final.error <= COMPLETE_RATIO * final.noise_floor
    truth = rc.true_values
    for key in ("bridge_damping.zeta", "elastic_bearings.compliance_m_N"):
        # the record fixes the midspan flexibility, which EI and the bearings share: EI ends
        # 0.14 % low and the compliance 1.2 % high, zeta 1.7 % high, each several of its
        # standard deviations (which take the noise as AR(1), not the 1 s wander); 5 % holds
        # the pair to the right values and not to this record's draw of the wander
        assert abs(final.values[key] / truth[key] - 1) < 0.05, (key, final.values[key])
    assert_reaches_its_optimum(rc, rounds[1])
