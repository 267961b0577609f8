"""Three campaigns of the series through ingest, modes, beam updating and ``ballast monitor``
(the default suite's end-to-end check; the whole series and the false alarms over noise seeds
are in test_monitor_series.py, slow)."""

from __future__ import annotations

import json
import shutil

import pytest

from ballast.cli import main
from pipeline.monitoring.estimates import COMPLIANCE, EI
from stages.monitor import monitor
from storage.delta import Store
from tests.monitoring._series import DATA, process, truth

NAMES = ["c0", "c1", "c2"]
STRUCTURE = "track-reference-series"


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("monitor") / "store"
    process(Store(root), [DATA / n / "campaign" for n in NAMES])
    return root


def monitor_json(capsys, store, *extra) -> dict:
    rc = main(["monitor", STRUCTURE, "--store", str(store), "--json", *extra])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def test_each_campaign_is_within_the_tolerances_of_its_truth(store, capsys):
    out = monitor_json(capsys, store)
    assert [c["campaign_id"] for c in out["campaigns"]] == [f"series-{n}" for n in NAMES]
    for c, name in zip(out["campaigns"], NAMES, strict=True):
        p = truth(name)["params"]
        assert c["date"] == truth(name)["date"]
        assert abs(c["EI_Nm2"] / p[EI] - 1) < 0.02, name
        if p[COMPLIANCE]:
            assert c["supports"] == "elastic_bearings"
            assert abs(c["bearing_compliance_m_N"] / p[COMPLIANCE] - 1) < 0.20, name
        else:
            assert c["bearing_compliance_m_N"] is None, name


def test_the_bearings_are_named_and_nothing_else(store, capsys):
    out = monitor_json(capsys, store)
    got = {(p["from"], p["to"]): p["changed"] for p in out["changes"]}
    assert got == {
        ("series-c0", "series-c1"): [],
        ("series-c1", "series-c2"): [COMPLIANCE],
        ("series-c0", "series-c2"): [COMPLIANCE],
    }
    assert out["trends"][EI]["identified"]
    slope = out["trends"][EI]
    alpha_true = truth("c0")["physics"]["temperature_law"]["alpha_per_K"]
    assert abs(slope["slope_rel_per_K"] - alpha_true) < 4 * abs(
        slope["slope_std_per_K"] / out["campaigns"][0]["EI_Nm2"]
    )


def test_without_the_temperature_the_change_could_be_environmental(store, capsys):
    out = monitor_json(capsys, store, "--no-temperature")
    first = out["changes"][0]
    assert first["changed"] == [EI] and first["verdict"] == "changed_or_environmental"
    assert any("could be environmental" in n for n in first["notes"])


def test_the_changes_table_carries_provenance(store):
    result = monitor(Store(store), STRUCTURE)
    # this settings' rows, not --no-temperature's (a re-run with the same content keeps the
    # rows as they were, created_at included: Store.merge)
    rows = [
        r for r in Store(store).read("changes").to_pylist() if r["input_hash"] == result.input_hash
    ]
    assert rows
    for r in rows:
        assert r["run_id"] and r["input_hash"] and r["code_version"] and r["created_at"]
        assert r["structure"] == STRUCTURE and r["campaign"] == r["to_campaign"]
    named = {(r["to_campaign"], r["param"]) for r in rows if r["named"] and r["real"]}
    assert named == {("series-c2", COMPLIANCE)}


def test_an_unknown_structure_is_exit_2_naming_it(store, capsys):
    rc = main(["monitor", "no-such-bridge", "--store", str(store)])
    err = capsys.readouterr().err
    assert rc == 2 and "no-such-bridge" in err and STRUCTURE in err


def test_a_campaign_without_modes_is_exit_2_naming_the_step(tmp_path, capsys):
    from stages.ingest import ingest

    fresh = tmp_path / "store"
    ingest(Store(fresh), DATA / "c0" / "campaign")
    rc = main(["monitor", STRUCTURE, "--store", str(fresh)])
    err = capsys.readouterr().err
    assert rc == 2 and "series-c0" in err and "ballast oma" in err


def test_a_bad_date_is_refused_naming_the_key(tmp_path, capsys):
    folder = tmp_path / "campaign"
    shutil.copytree(DATA / "c0" / "campaign", folder)
    toml = folder / "campaign.toml"
    toml.write_text(toml.read_text().replace('date = "2021-05-12"', 'date = "12 May 2021"'))
    rc = main(["ingest", str(folder), "--store", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2 and "campaign.date" in err and "campaign.toml" in err


def test_the_monitoring_page_shows_the_trends_and_the_changes(store, capsys, tmp_path):
    page = tmp_path / "monitor.html"
    out = monitor_json(capsys, store, "--report", str(page))
    assert out["report"] == str(page.resolve())
    text = page.read_text()
    assert text.count("data:image/png;base64,") == 1
    for c in out["campaigns"]:
        assert c["campaign_id"] in text
    assert "series-c1 -&gt; series-c2 (consecutive): changed: " + COMPLIANCE in text
    assert "Temperature trends" in text and "%/K" in text
