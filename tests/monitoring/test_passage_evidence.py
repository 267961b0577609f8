"""Passage evidence (pipeline/monitoring/passages.py): the earlier campaign's beam on the later
campaign's passage (tests/monitoring/passage_data, the independent FE). Default suite: two
campaigns of the series (c1 -> c2, the bearings soften), about 30 s; the whole series is in
test_monitor_series.py (slow)."""

from __future__ import annotations

import pytest

from pipeline.diagnosis.diagnose import COMPLETE_RATIO
from pipeline.monitoring.estimates import EI
from pipeline.monitoring.passages import EXCESS_FLOORS, BeamState, PassageEvidence, PassageFit
from stages.monitor import PASSAGE_PARAM, MonitorSettings, monitor
from storage.delta import Store
from tests.monitoring._series import process, structural_changes, truth
from tests.monitoring.series_passages import passage_campaign
from tests.track_reference import series

NAMES = ["c1", "c2"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("passages")
    folders = [passage_campaign(n, root / "campaigns") for n in NAMES]
    process(Store(root / "store"), folders, beam=False)
    return Store(root / "store")


@pytest.fixture(scope="module")
def result(store):
    return monitor(store, series.STRUCTURE_ID)


@pytest.fixture(scope="module")
def pair(result):
    (only,) = result.monitoring.pairs
    return only


def test_the_earlier_beam_explains_its_own_passage_to_the_noise(pair):
    # the beam as the modes found it, with the record's form (axles, held track): the
    # diagnosis's "complete" rule
    assert pair.passage.own.ratio < COMPLETE_RATIO


def test_the_bearings_show_on_the_new_passage_and_agree_with_the_modes(pair):
    a, b = truth(NAMES[0]), truth(NAMES[1])
    true = structural_changes(a, b)
    # two campaigns give no temperature trend: the deck's EI, 7 K colder (2.1 %, many sigmas
    # of the change), is named as possibly environmental beside the true change
    ei = next(p for p in pair.params if p.name == EI)
    assert abs(b["params"][EI] - a["params"][EI]) > 2 * pair.z_crit * ei.delta_std
    assert set(pair.changed) == {*true, EI} and pair.environmental_possible
    assert pair.passage.changed == bool(true)
    # a settlement while the train is on the span (ElasticBearings.signature)
    assert pair.passage.where()[1] == "quasi_static"
    assert any(n.startswith("passage evidence agrees (a change)") for n in pair.notes)
    assert pair.as_json()["passage"]["agrees"]


def test_the_changes_table_has_the_passage_row(store, result, pair):
    rows = [
        r
        for r in store.read("changes").to_pylist()
        if r["input_hash"] == result.input_hash and r["param"] == PASSAGE_PARAM
    ]
    assert len(rows) == 1 and rows[0]["to_campaign"] == pair.after and not rows[0]["named"]
    assert rows[0]["delta"] == pair.passage.excess and rows[0]["real"] == pair.passage.changed


def test_no_passages_skips_the_evidence(store):
    (only,) = monitor(store, series.STRUCTURE_ID, MonitorSettings(passages=False)).monitoring.pairs
    assert only.passage is None and not any("passage" in n for n in only.notes)


def fit(ratio: float, quasi: float) -> PassageFit:
    bands = {"quasi_static": quasi, "first_mode": 1.0, "higher": 1.0}
    return PassageFit("c", "P1", ratio, {"before": 1.0, "after": ratio}, bands, 1.5, 1.3e11)


def evidence(own: float, new: float) -> PassageEvidence:
    state = BeamState(1.3e11, 0.0, 0.01, 2e9)
    return PassageEvidence("a", "b", state, 0.0, fit(own, own), fit(new, new))


def test_the_excess_is_the_added_misfit_in_quadrature():
    ev = evidence(3.0, 5.0)
    assert ev.excess == pytest.approx(4.0) and ev.changed
    assert evidence(3.0, 2.0).excess == 0.0
    assert not evidence(1.0, (1.0 + 0.99 * EXCESS_FLOORS**2) ** 0.5).changed


def test_a_disagreement_is_stated_either_way():
    assert evidence(1.0, 1.05).note(["base.EI_Nm2"]).startswith("disagreement: the modes name")
    assert evidence(1.0, 5.0).note([]).startswith("disagreement: the modes name no change")
    assert evidence(1.0, 1.05).note([]).startswith("passage evidence agrees (no change)")
