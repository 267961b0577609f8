"""A calibration's extra start: the EI whose first mode rings at the frequency of the record's
own free vibration.  On an undamped reference record (tests/reference, not our simulator) a
start 4 % off lands within the grid's f1 error of the true EI, where a misfit whose basins are
about 1 % of EI apart (the free vibration's phase) has its global minimum."""

from dataclasses import replace

import pytest

from pipeline.calibration.fit import _start_and_space, anchored_start
from pipeline.physics.effects import ParamSetting
from pipeline.physics.model import Model
from tests.support.reference_cases import load_case


@pytest.mark.parametrize("factor", [0.96, 1.04])
def test_anchored_ei_from_the_records_tail(factor):
    rc = load_case("none_s00")
    ei0 = rc.true_values["base.EI_Nm2"] * factor
    case = replace(rc.case, EI_Nm2=ei0)
    model = Model(case, [], base={"EI_Nm2": ParamSetting(ei0, True, (0.5 * ei0, 1.5 * ei0))})
    start, space = _start_and_space(model, rc.record, None, 1.0)
    start["base.t_entry_s"] = rc.true_values["base.t_entry_s"]
    anchored = anchored_start(model, rc.record, start, space)
    assert anchored is not None
    # the default grid's f1 is 0.05 % high (docs/physics.md): its EI comes out that much low
    assert anchored["base.EI_Nm2"] == pytest.approx(rc.true_values["base.EI_Nm2"], rel=2e-3)


def test_no_anchor_when_ei_is_not_fitted():
    rc = load_case("none_s00")
    model = Model(rc.case, [])
    start, space = _start_and_space(model, rc.record, None, 1.0)
    assert anchored_start(model, rc.record, start, space) is None


def test_no_anchor_when_the_start_already_rings_at_the_tails_frequency():
    # a start whose first mode is the tail's, to within ANCHOR_SIGMAS of its standard
    # deviation, is searched once (the extra start would be the same search)
    rc = load_case("none_s00")
    ei0 = rc.true_values["base.EI_Nm2"] * 1.04
    case = replace(rc.case, EI_Nm2=ei0)
    model = Model(case, [], base={"EI_Nm2": ParamSetting(ei0, True, (0.5 * ei0, 1.5 * ei0))})
    start, space = _start_and_space(model, rc.record, None, 1.0)
    start["base.t_entry_s"] = rc.true_values["base.t_entry_s"]
    anchored = anchored_start(model, rc.record, start, space)
    assert anchored is not None
    assert anchored_start(model, rc.record, anchored, space) is None
