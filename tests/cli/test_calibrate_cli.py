"""``ballast calibrate`` through the store on ../shared/data/sample-campaign."""

import json
import subprocess
import sys
from pathlib import Path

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
        assert p["params"]["bridge_damping.zeta"]["identifiable"] is True
        png = Path(p["figure"])
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    s = Store(store)
    assert s.read("calibrations").num_rows == 2 and s.read("ledger").num_rows == 2
    # joint: one EI and one damping for both passages
    r = run(
        "calibrate",
        "sample-campaign",
        "--all",
        "--joint",
        "--model",
        str(model),
        "--store",
        store,
        "--json",
    )
    assert r.returncode == 0, r.stderr
    joint = json.loads(r.stdout)
    assert joint["shared"] == ["base.EI_Nm2", "bridge_damping.zeta"]
    zetas = {p["params"]["bridge_damping.zeta"]["value"] for p in joint["passages"]}
    assert len(zetas) == 1
    # Sobol of the passage at its calibrated values: the damping and EI move the record
    r = run(
        "sensitivity",
        "sample-campaign",
        "--passage",
        "P1",
        "--model",
        str(model),
        "--store",
        store,
        "--n",
        "16",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    sens = json.loads(r.stdout)
    assert sens["passage"] == "P1" and set(sens["outputs"]) == {"peak", "correlation"}
    assert set(sens["outputs"]["peak"]) == {"base.EI_Nm2", "bridge_damping.zeta"}
    assert set(sens["outputs"]["peak"]["base.EI_Nm2"]) == {"S1", "S1_conf", "ST", "ST_conf"}
    # the peak is a quasi-static 1 mm: EI (+-50 %) governs it, the damping hardly
    assert sens["outputs"]["peak"]["base.EI_Nm2"]["ST"] > 0.9
    assert s.read("sensitivity").num_rows == 4
    bad_n = run(
        "sensitivity",
        "sample-campaign",
        "--passage",
        "P1",
        "--model",
        str(model),
        "--store",
        store,
        "--n",
        "100",
    )
    assert bad_n.returncode == 2 and "power of 2" in bad_n.stderr
    bad = run(
        "calibrate", "sample-campaign", "--passage", "P9", "--model", str(model), "--store", store
    )
    assert bad.returncode == 2 and "has no passage 'P9'" in bad.stderr
