"""``ballast calibrate`` through the store on ../shared/data/sample-campaign."""

import json
import subprocess
import sys

import pytest

from storage.delta import Store
from tests.conftest import SHARED_DATA

pytestmark = pytest.mark.skipif(
    not (SHARED_DATA / "sample-campaign").is_dir(),
    reason=f"shared test data not found at {SHARED_DATA}",
)


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "ballast", *args], capture_output=True, text=True, timeout=600
    )


def test_calibrate_all_passages_writes_calibrations_and_ledger(tmp_path):
    store = str(tmp_path / "s")
    assert run("ingest", str(SHARED_DATA / "sample-campaign"), "--store", store).returncode == 0
    assert run("oma", "sample-campaign", "--store", store).returncode == 0
    assert run("update-beam", "sample-campaign", "--store", store, "--modes", "1").returncode == 0
    model = tmp_path / "damping.toml"
    model.write_text(
        'name = "base+damping"\n[base]\nEI_Nm2 = { fit = true }\n[effects.bridge_damping]\n'
    )
    r = run(
        "calibrate", "sample-campaign", "--all", "--model", str(model), "--store", store, "--json"
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert [p["passage"] for p in out["passages"]] == ["P1", "P2"]
    for p in out["passages"]:
        assert set(p) >= {
            "passage",
            "model_version",
            "params",
            "error",
            "correlation",
            "noise_floor",
        }
        assert p["error"] < 1.5 * p["noise_floor"]
        assert set(p["params"]["bridge_damping.zeta"]) >= {"value", "std", "identifiable"}
    s = Store(store)
    assert s.read("calibrations").num_rows == 2 and s.read("ledger").num_rows == 2
    bad = run(
        "calibrate", "sample-campaign", "--passage", "P9", "--model", str(model), "--store", store
    )
    assert bad.returncode == 2 and "has no passage 'P9'" in bad.stderr
