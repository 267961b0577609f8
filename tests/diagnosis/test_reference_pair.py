"""A pair verdict on an independent record (tests/reference/data/three: bogie axles, 4 %
damping and bearings of 1e10 N/m, made by the reference FE code).  With the axles in the model,
neither damping nor the bearings alone explains the record (damping alone goes to an
implausible 80 %, the bearings alone stay masked by the undamped ringing) and a load spread
stands in; the pair search of pipeline/diagnosis/diagnose.py finds the two together, and the
next round ends ``none``.  The default suite runs the pair step itself; the loop's round from
the axles (a few minutes: three differential evolutions) and
test_reference_loop.py::test_three_hidden_found_in_turn (the whole loop from the bare base with
the full library) are slow."""

from __future__ import annotations

import pytest

from pipeline.calibration.fit import calibrate
from pipeline.diagnosis.diagnose import COMPLETE_RATIO, _Judge, _refit, global_refit
from pipeline.diagnosis.loop import version_from_text
from pipeline.diagnosis.ranking import Candidate
from pipeline.diagnosis.residual import Whitener
from tests.diagnosis.test_reference_loop import assert_reaches_its_optimum, verdicts
from tests.support.reference_cases import base_text, load_case, run_loop


def _candidate(effect: str) -> Candidate:
    nan = float("nan")
    return Candidate(effect=effect, score=nan, p_value=nan, dof=1, expected_error=nan)


def test_the_pair_step_names_two_effects_no_single_one_explains(tmp_path):
    """The pair rule on the case's second round, without the scan: the load spread that stood
    in is significant alone but leaves 4.4x the floor; damping and bearings refitted together
    reach the floor and pass against it, so they are the verdict."""
    rc = load_case("three")
    model = version_from_text(base_text(("axle_loads",)), tmp_path / "m.toml").build(rc.case)
    parent = calibrate(model, rc.record, identify=False, seed=0)
    whiten = Whitener.from_quiet(rc.record.w_m[rc.record.quiet])
    judge = _Judge(rc.record, parent, whiten, 10, 0.01)
    spread = _candidate("load_dispersion")
    judge(spread, _refit(model, "load_dispersion", rc.record, parent.values, 0))
    assert judge.best is not None and not judge.complete
    judge.single = judge.best
    pair = _candidate("bridge_damping+elastic_bearings")
    effects = ("bridge_damping", "elastic_bearings")
    judge.pair(pair, global_refit(model, effects, rc.record, parent.values, 0))
    assert judge.best[1] is pair and judge.complete, (spread.refit_error, pair.refit_error)
    assert abs(pair.params["bridge_damping.zeta"] / 0.04 - 1) < 0.05, pair.params


@pytest.mark.slow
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
