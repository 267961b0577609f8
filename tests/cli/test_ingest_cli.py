"""``ballast ingest`` on good and bad campaigns: messages, exit codes, and a store that loses
nothing when an ingest is refused."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from storage.delta import Store

TABLES = ("accel", "laser", "qa", "runs")


def ingest(folder: Path, store: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ballast", "ingest", str(folder), "--store", str(store), *extra],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_json_keys_and_rerun(tiny_campaign, tmp_path):
    r = ingest(tiny_campaign, tmp_path / "s", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out) >= {"campaign", "files", "qa", "store"}
    kinds = {f["kind"] for f in out["files"]}
    assert kinds == {"cbox", "cbox_sidecar", "sensortool", "miniseed", "manifest"}
    assert all(set(f) >= {"path", "sha256", "kind", "samples"} for f in out["files"])
    assert all(
        set(q) >= {"stream", "check", "value", "unit", "severity", "message"} for q in out["qa"]
    )
    again = ingest(tiny_campaign, tmp_path / "s")
    assert again.returncode == 0 and "nothing new" in again.stdout


def _break(folder: Path, how: str) -> str:
    toml = folder / "campaign.toml"
    text = toml.read_text()
    if how == "path":
        toml.write_text(text.replace('"laser/p2.csv"', '"../outside.csv"'))
        return "passages[1].laser_files[0]: expected a path inside the campaign folder"
    if how == "duplicate":
        toml.write_text(text.replace('id = "A2"', 'id = "A1"'))
        return "accelerometers[0].id: expected ids unique in the campaign, found 'A1' 2 times"
    if how == "no_data":
        toml.write_text(
            text + '\n[[accelerometers]]\nid = "A9"\nnslc = "XX.C9.01.HNZ"\nx_m = 1.0\n'
            "sensitivity_counts_per_ms2 = 1.0\n"
        )
        return "accelerometers ['A9'] have no data"
    if how == "no_sensor":
        shutil.copy(folder / "accel" / "C1.mseed", folder / "accel" / "C1b.mseed")
        toml.write_text(text.replace('nslc = "XX.C1.01.HNZ"', 'nslc = "XX.C7.01.HNZ"'))
        return "have no sensor in campaign.toml"
    if how == "empty":
        (folder / "laser" / "p2.csv").write_text("")
        return "laser/p2.csv: the file is empty"
    if how == "unknown_key":
        toml.write_text(text.replace("[bridge]\n", "[bridge]\nspan_ft = 3\n"))
        return "bridge.span_ft: expected no such key"
    raise AssertionError(how)


@pytest.mark.parametrize(
    "how", ["path", "duplicate", "no_data", "no_sensor", "empty", "unknown_key"]
)
def test_bad_campaign_is_refused_and_nothing_is_lost(tiny_campaign, tmp_path, how):
    store_dir = tmp_path / "s"
    good = tmp_path / "good"
    shutil.copytree(tiny_campaign, good)
    assert ingest(good, store_dir).returncode == 0
    store = Store(store_dir)
    before = {t: (store.version(t), store.read(t).num_rows) for t in TABLES}
    expected = _break(tiny_campaign, how)
    r = ingest(tiny_campaign, store_dir)
    assert r.returncode == 2, r.stdout
    assert expected in r.stderr
    assert r.stdout == ""
    assert {t: (store.version(t), store.read(t).num_rows) for t in TABLES} == before
