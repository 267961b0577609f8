"""The whole series (six campaigns) and ten unchanged pairs through ingest, modes, beam updating
and ``ballast monitor`` (slow: about 25 s a campaign), and the series with its passages (the
passage evidence of every pair). What should be named comes from the generator's
truth files, not from this file."""

from __future__ import annotations

import json

import pytest

from ballast.cli import main
from pipeline.diagnosis.diagnose import COMPLETE_RATIO
from pipeline.monitoring.compare import ALPHA
from pipeline.monitoring.estimates import COMPLIANCE, EI
from stages.monitor import monitor
from storage.delta import Store
from tests.monitoring._series import DATA, process, structural_changes, truth
from tests.monitoring.series_passages import passage_campaign, unchanged_pair_passages
from tests.track_reference import series

pytestmark = pytest.mark.slow
NAMES = [c.name for c in series.SERIES]
N_PAIRS = 10


def monitor_json(capsys, store, structure, *extra) -> dict:
    rc = main(["monitor", structure, "--store", str(store), "--json", *extra])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("series") / "store"
    process(Store(root), [DATA / n / "campaign" for n in NAMES])
    return root


def test_every_change_is_named_and_nothing_else(store, capsys):
    out = monitor_json(capsys, store, series.STRUCTURE_ID)
    ids = {f"series-{n}": n for n in NAMES}
    for pair in out["changes"]:
        a, b = truth(ids[pair["from"]]), truth(ids[pair["to"]])
        assert sorted(pair["changed"]) == sorted(structural_changes(a, b)), pair
    for c in out["campaigns"]:
        p = truth(ids[c["campaign_id"]])["params"]
        assert abs(c["EI_Nm2"] / p[EI] - 1) < 0.02, c
        if p[COMPLIANCE]:
            assert abs(c["bearing_compliance_m_N"] / p[COMPLIANCE] - 1) < 0.20, c


def test_the_hot_day_could_be_environmental_without_the_temperature(store, capsys):
    out = monitor_json(capsys, store, series.STRUCTURE_ID, "--no-temperature")
    last = next(p for p in out["changes"] if p["to"] == "series-c5" and p["kind"] == "consecutive")
    assert last["changed"] == [EI] and last["environmental_possible"]


def test_false_alarms_over_unchanged_pairs(tmp_path):
    """Ten unchanged pairs with their passages (one FE run, each campaign its own noise): the
    modes name nothing and the passages add less than the threshold, in each."""
    root, store = tmp_path / "pairs", tmp_path / "store"
    pairs = [series.unchanged_pair(k) for k in range(N_PAIRS)]
    for c in (c for pair in pairs for c in pair):
        series.write_campaign(c, root)
    unchanged_pair_passages(pairs, tmp_path / "passages")
    folders = [
        passage_campaign(c.name, tmp_path / "with", root, tmp_path / "passages")
        for pair in pairs
        for c in pair
    ]
    process(Store(store), folders, beam=False)
    alarms, passage_alarms = [], []
    for k in range(N_PAIRS):
        (pair,) = monitor(Store(store), f"series-pair-{k:02d}").monitoring.pairs
        alarms += [pair.as_json()] if pair.verdict != "none" else []
        passage_alarms += [pair.notes] if pair.passage.changed else []
    assert len(alarms) / N_PAIRS <= ALPHA, alarms
    assert len(passage_alarms) / N_PAIRS <= ALPHA, passage_alarms


@pytest.fixture(scope="module")
def passage_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("series-passages")
    folders = [passage_campaign(n, root / "campaigns") for n in NAMES]
    process(Store(root / "store"), folders, beam=False)
    return Store(root / "store")


def test_every_passage_agrees_with_the_truth(passage_store):
    ids = {f"series-{n}": n for n in NAMES}
    pairs = monitor(passage_store, series.STRUCTURE_ID).monitoring.pairs
    # consecutive pairs and each against the first
    assert len(pairs) == 2 * len(NAMES) - 3
    for pair in pairs:
        true = structural_changes(truth(ids[pair.before]), truth(ids[pair.after]))
        assert pair.passage.own.ratio < COMPLETE_RATIO, pair.notes
        assert pair.passage.changed == bool(true), pair.notes
        assert any(n.startswith("passage evidence agrees") for n in pair.notes), pair.notes
