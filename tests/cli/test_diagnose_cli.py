"""The loop through the command line on a synthetic campaign with a hidden laser drift:
diagnose names it, ``model add`` writes the next version, calibrate fills its ledger row and the
error falls to the noise; a user's effect in a module next to the model file is
contract-checked and ranked with the built-in ones, and so is one from an installed package
(the ``ballast.effects`` entry-point group)."""

import json
import os
import shutil

import pytest

from pipeline.synth.campaign import PassageSpec, SynthSpec, write_synthetic_campaign
from storage.delta import Store
from tests.support.cli import run_ballast
from tests.support.effect_plugin import NAME as EP_EFFECT
from tests.support.effect_plugin import install_plugin

USER_EFFECT = '''
from dataclasses import dataclass

from pipeline.physics.effects import Effect, Param, register


@register
@dataclass(frozen=True)
class LaserGain(Effect):
    """A gain error of the lasers (a user's effect for the test)."""

    name = "laser_gain"
    category = "measurement"
    params = (Param("gain", "1", 0.0, (-0.1, 0.1), 0.0, "relative gain error"),)
    summary = "the lasers read w (1 + gain)"
    signature = "scales the whole record"

    def output(self, t_s, w_m, p):
        return w_m * (1.0 + p["gain"])
'''


ENV = dict(os.environ)


def run(*args):
    return run_ballast(*args, env=ENV)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("loop")
    # an installed package's effect (entry point) beside the module-path one
    site = install_plugin(root)
    ENV["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
    spec = SynthSpec(
        campaign_id="drift-span",
        passages=(
            PassageSpec(
                "P1",
                110.0,
                effects=(
                    ("bridge_damping", {"zeta": 0.02}),
                    ("sensor_drift", {"drift_m_s": 2.5e-6}),
                ),
            ),
        ),
    )
    write_synthetic_campaign(root / "camp", root / "truth.json", spec, seed=3)
    store = str(root / "store")
    for args in (
        ("ingest", str(root / "camp")),
        ("oma", "drift-span"),
        ("update-beam", "drift-span", "--modes", "1"),
    ):
        r = run(*args, "--store", store)
        assert r.returncode == 0, r.stderr
    (root / "my_effects.py").write_text(USER_EFFECT)
    model = root / "base.toml"
    model.write_text(
        'name = "base"\nplugins = ["my_effects.py"]\n[base]\nEI_Nm2 = { fit = true }\n'
        "[effects.bridge_damping]\n"
    )
    return root, store, model


@pytest.mark.slow
def test_diagnose_add_calibrate_ledger(campaign):
    _, store, model = campaign
    r = run("model", "check", str(model), "--json")
    assert r.returncode == 0, r.stderr
    # the user's effect is not in this model, so it is checked when diagnose ranks it
    r = run(
        "diagnose",
        "drift-span",
        "--passage",
        "P1",
        "--model",
        str(model),
        "--store",
        store,
        "--json",
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert set(d) >= {
        "passage",
        "model_version",
        "error",
        "correlation",
        "noise_floor",
        "windows",
        "bands",
        "candidates",
        "verdict",
    }
    assert [w["name"] for w in d["windows"]][:2] == ["before", "transit_1"]
    assert [b["name"] for b in d["bands"]] == ["quasi_static", "first_mode", "higher"]
    for c in d["candidates"]:
        assert set(c) >= {"effect", "score", "p_value", "expected_error", "refit_error", "params"}
    assert {"laser_gain", EP_EFFECT} <= {c["effect"] for c in d["candidates"]}
    assert d["verdict"] == "sensor_drift"
    assert d["error"] > 1.5 * d["noise_floor"]
    r = run("model", "add", str(model), "sensor_drift", "--json")
    assert r.returncode == 0, r.stderr
    added = json.loads(r.stdout)
    assert added["parent"] == d["model_version"] and added["added"] == "sensor_drift"
    r = run(
        "calibrate",
        "drift-span",
        "--passage",
        "P1",
        "--model",
        added["model"],
        "--store",
        store,
        "--json",
    )
    assert r.returncode == 0, r.stderr
    cal = json.loads(r.stdout)
    assert cal["error"] < 1.5 * cal["noise_floor"]
    drift = cal["params"]["sensor_drift.drift_m_s"]
    assert abs(drift["value"] - 2.5e-6) < 3 * drift["std"]
    r = run("ledger", "drift-span", "--store", store, "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["rows"]
    assert [x["model_version"] for x in rows] == [d["model_version"], added["model_version"]]
    assert rows[1]["error"] < rows[0]["error"] / 2
    assert rows[1]["parent"] == rows[0]["model_version"]
    # the next round: nothing left to find
    r = run(
        "diagnose",
        "drift-span",
        "--passage",
        "P1",
        "--model",
        added["model"],
        "--store",
        store,
        "--json",
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["verdict"] == "none"
    assert Store(store).read("diagnoses").num_rows == 2


def test_the_loop_through_the_commands_on_the_demo_store(small_demo, tmp_path):
    """The fast version of the test above: the small demo's store (built once per session),
    its unknown-weight passage P2 and its base model, round by round through the commands."""
    store = tmp_path / "store"
    shutil.copytree(small_demo.store, store, symlinks=True)
    base = tmp_path / "base.toml"
    shutil.copy(small_demo.out / "models" / "base.toml", base)
    where = ("demo-span", "--passage", "P2", "--store", str(store), "--json")
    r = run("diagnose", *where, "--model", str(base), "--no-time-stepping")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["verdict"] == "bridge_damping" and d["error"] > 1.5 * d["noise_floor"]
    r = run("model", "add", str(base), d["verdict"], "--json")
    assert r.returncode == 0, r.stderr
    added = json.loads(r.stdout)
    assert added["parent"] == d["model_version"]
    r = run("calibrate", *where, "--model", added["model"])
    assert r.returncode == 0, r.stderr
    cal = json.loads(r.stdout)
    assert cal["error"] < 1.5 * cal["noise_floor"]
    r = run("ledger", "demo-span", "--store", str(store), "--json")
    assert r.returncode == 0, r.stderr
    rows = {x["model_version"]: x for x in json.loads(r.stdout)["rows"] if x["passage"] == "P2"}
    child = rows[added["model_version"]]
    assert child["parent"] == d["model_version"]
    assert child["error"] < rows[d["model_version"]]["error"] / 2
    r = run("diagnose", *where, "--model", added["model"], "--no-time-stepping")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["verdict"] == "none"


def test_bad_effect_and_duplicates_are_refused(tmp_path):
    model = tmp_path / "base.toml"
    model.write_text('name = "base"\n[effects.bridge_damping]\n')
    r = run("model", "add", str(model), "sensor_drfit")
    assert r.returncode == 2 and "sensor_drift" in r.stderr
    r = run("model", "add", str(model), "bridge_damping")
    assert r.returncode == 2 and "already has 'bridge_damping'" in r.stderr
