"""The ``ballast`` command as a user runs it: a real subprocess, JSON on stdout, exit codes."""

import json
import subprocess
import sys
from pathlib import Path

import pytest


def ballast(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ballast", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_effects_json_keys():
    r = ballast("effects", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    names = {e["name"] for e in data["effects"]}
    assert {
        "bridge_damping",
        "ballast_coupling",
        "elastic_bearings",
        "axle_loads",
        "load_scale",
        "speed_error",
        "sensor_drift",
    } <= names
    for e in data["effects"]:
        assert set(e) >= {"name", "category", "params"}
        for p in e["params"]:
            assert set(p) >= {"name", "unit", "default", "neutral", "bounds"}
    kf = next(p for e in data["effects"] if e["name"] == "ballast_coupling" for p in e["params"])
    assert kf["neutral"] is None and kf["neutral_is_infinite"]


def test_effects_text():
    r = ballast("effects")
    assert r.returncode == 0 and "bridge_damping" in r.stdout and "signature:" in r.stdout


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[effects.magic]\n", "unknown effect 'magic'; registered effects:"),
        ("[effects.bridge_damping]\nzeta = 2.0\n", "must be in the range [0.0, 1.0] 1; got 2.0"),
        ("[effects.ballast_coupling]\nkf_MPa = 490\n", "did you mean 'kf_Pa'?"),
    ],
)
def test_bad_model_file_exits_2_naming_the_key(tmp_path, capsys, text, expected):
    """In-process (``ballast.cli.main``): the refusal, not the interpreter start, is tested."""
    from ballast.cli import main

    model = tmp_path / "bad.toml"
    model.write_text(text)
    for argv in (
        ("model", "check", str(model)),
        ("velocity-study", "--model", str(model), "--speeds", "100", "110", "10"),
    ):
        code = main(list(argv))
        out, err = capsys.readouterr()
        assert code == 2, (argv, out, err)
        assert expected in err and str(model) in err
        assert out == ""


def test_model_check_prints_the_version(tmp_path):
    model = tmp_path / "m.toml"
    model.write_text('name = "x"\n[effects.bridge_damping]\nzeta = 0.03\n')
    r = ballast("model", "check", str(model), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["model_version"]) == 8
    assert out["effects"][0]["params"]["zeta"]["value"] == 0.03


def test_velocity_study_json(tmp_path):
    plot = tmp_path / "vs.png"
    r = ballast(
        "velocity-study",
        "--json",
        "--zeta",
        "0",
        "0.05",
        "--speeds",
        "100",
        "300",
        "100",
        "--plot",
        str(plot),
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out) >= {"f1_Hz", "L_v_m", "curves"}
    assert out["L_v_m"] == 22.0
    assert [c["zeta"] for c in out["curves"]] == [0.0, 0.05]
    for c in out["curves"]:
        assert c["speed_kmh"] == [100.0, 200.0, 300.0]
        for v, a in zip(c["speed_kmh"], c["alpha"], strict=True):
            assert a == pytest.approx(v / 3.6 / (22.0 * out["f1_Hz"]))
        assert all(d > 0.9 for d in c["daf"])
    assert plot.stat().st_size > 10_000


def test_campaign_velocity_study_is_refused_clearly(tmp_path):
    r = ballast("velocity-study", "--campaign", "x", "--passage", "P1", "--store", str(tmp_path))
    assert r.returncode == 2 and "campaign 'x' has not been ingested" in r.stderr
    r = ballast("velocity-study", "--campaign", "x")
    assert r.returncode == 2 and "go together" in r.stderr
