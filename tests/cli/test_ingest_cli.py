"""``ballast ingest`` on good and bad campaigns: messages, exit codes, and a store that loses
nothing when an ingest is refused."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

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


def test_bad_campaign_is_refused_and_nothing_is_lost(tiny_campaign, tmp_path):
    """Through the real entry point (the corpus of tests/cli/test_bad_input.py runs in-process)."""
    store_dir = tmp_path / "s"
    good = tmp_path / "good"
    shutil.copytree(tiny_campaign, good)
    assert ingest(good, store_dir).returncode == 0
    store = Store(store_dir)
    before = {t: (store.version(t), store.read(t).num_rows) for t in TABLES}
    toml = tiny_campaign / "campaign.toml"
    toml.write_text(toml.read_text().replace("[bridge]\n", "[bridge]\nspan_ft = 3\n"))
    r = ingest(tiny_campaign, store_dir)
    assert r.returncode == 2, r.stdout
    assert "bridge.span_ft: expected no such key" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""
    assert {t: (store.version(t), store.read(t).num_rows) for t in TABLES} == before
