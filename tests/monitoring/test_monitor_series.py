"""The whole series (six campaigns) and ten unchanged pairs through ingest, modes, beam updating
and ``ballast monitor`` (slow: about 25 s a campaign). What should be named comes from the
generator's truth files, not from this file."""

from __future__ import annotations

import json

import pytest

from ballast.cli import main
from pipeline.monitoring.compare import ALPHA
from pipeline.monitoring.estimates import COMPLIANCE, EI, ZETA
from storage.delta import Store
from tests.monitoring._series import DATA, process, truth
from tests.track_reference import series

pytestmark = pytest.mark.slow
NAMES = [c.name for c in series.SERIES]
N_PAIRS = 10


def monitor_json(capsys, store, structure, *extra) -> dict:
    rc = main(["monitor", structure, "--store", str(store), "--json", *extra])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def structural_changes(a: dict, b: dict) -> list[str]:
    """The named parameters whose true value differs between two truth files, temperature
    aside (the deck's EI at the reference temperature)."""
    pa, pb = a["physics"], b["physics"]
    out = []
    if abs(pb["deck_EI_at_T_ref_Nm2"] / pa["deck_EI_at_T_ref_Nm2"] - 1) > 1e-6:
        out.append(EI)
    if a["params"][COMPLIANCE] != b["params"][COMPLIANCE]:
        out.append(COMPLIANCE)
    if a["params"][ZETA] != b["params"][ZETA]:
        out.append(ZETA)
    return out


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


def test_false_alarms_over_unchanged_pairs(tmp_path, capsys):
    root, store = tmp_path / "pairs", tmp_path / "store"
    folders = []
    for k in range(N_PAIRS):
        for c in series.unchanged_pair(k):
            series.write_campaign(c, root)
            folders.append(root / c.name / "campaign")
    process(Store(store), folders, beam=False)
    alarms = []
    for k in range(N_PAIRS):
        out = monitor_json(capsys, store, f"series-pair-{k:02d}")
        alarms += [p for p in out["changes"] if p["verdict"] != "none"]
    assert len(alarms) / N_PAIRS <= ALPHA, alarms
