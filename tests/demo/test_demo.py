"""``ballast demo`` checked against the synthetic truth it was made from: the hidden effects
found, the modes within 0.5 %, EI within 2 %, the error falling to the noise floor, and the
parameters the loop fitted within 3 standard deviations of their hidden values.  The default
suite runs the smaller demo (tests/support/demo_run.py); the full-size demo is slow-marked."""

from itertools import pairwise

import pytest

from pipeline.synth.demo import DEMO_PASSAGES, hidden_effects
from tests.support.demo_run import SMALL, run_demo

#: The issue's tolerances: identified frequencies within 0.5 % of the truth, EI within 2 %.
F_TOL, EI_TOL = 0.005, 0.02
#: Above this multiple of the noise floor a model is not complete (pipeline/diagnosis).
COMPLETE = 1.5


def check_against_truth(summary: dict, truth: dict) -> None:
    modes = {(m["kind"], m["order"]): m["f_Hz"] for m in summary["modes"]}
    for m in truth["modes"]:
        key = (m["kind"], m["order"])
        assert key in modes, f"mode {key} not identified: {sorted(modes)}"
        assert abs(modes[key] / m["f_Hz"] - 1) < F_TOL, (key, modes[key], m["f_Hz"])
    assert abs(summary["EI_Nm2"] / truth["structure"]["EI"] - 1) < EI_TOL
    specs = {p.id: p for p in DEMO_PASSAGES}
    assert {p["passage"] for p in summary["passages"]} == set(truth["passages"])
    for p in summary["passages"]:
        t = truth["passages"][p["passage"]]
        hidden = hidden_effects(specs[p["passage"]])
        assert sorted(p["effects_found"]) == sorted(hidden), (p["passage"], p["effects_found"])
        assert p["final_verdict"] == "none"
        errors = [s["error"] for s in p["steps"]]
        assert all(a > b for a, b in pairwise(errors)), errors
        final = p["steps"][-1]
        assert final["error"] < COMPLETE * final["noise_floor"]
        for s, child in pairwise(p["steps"]):
            assert child["effects"] == s["effects"] + [s["verdict"]]
        params = final["params"]
        for effect, values in t["effects"].items():
            for name, value in values.items():
                key = f"{effect}.{name}"
                v = params[key]
                assert abs(v["value"] - value) < 3 * v["std"], (key, v, value)


def test_small_demo_finds_what_was_hidden(small_demo):
    s = small_demo.summary
    check_against_truth(s, small_demo.truth)
    (p,) = s["passages"]
    assert not p["weights_known"]
    assert "load_scale" in p["steps"][0]["effects"]  # the base fits an unknown train's weight
    assert small_demo.report.is_file()
    assert (small_demo.out / "models" / "base+bridge_damping.toml").is_file()


@pytest.mark.slow
def test_rerun_writes_nothing_new(small_demo):
    """The same inputs again: same summary numbers, no new rows in the store."""
    from storage.delta import Store

    store = Store(small_demo.store)
    tables = ("ledger", "calibrations", "diagnoses", "modes", "poles", "sensitivity", "qa")
    before = {t: store.version(t) for t in tables}
    again = run_demo(small_demo.out, *SMALL)
    after = {t: store.version(t) for t in before}
    assert after == before
    assert again.summary["passages"][0]["steps"][-1]["error"] == pytest.approx(
        small_demo.summary["passages"][0]["steps"][-1]["error"], rel=1e-9
    )


@pytest.mark.slow
def test_full_demo(tmp_path):
    run = run_demo(tmp_path / "out")
    check_against_truth(run.summary, run.truth)
    assert len(run.summary["passages"]) == 3
    print(f"full demo: {run.seconds:.0f} s wall, {sum(run.summary['cpu_s'].values()):.0f} s CPU")


def test_velocity_study_of_a_demo_passage(small_demo):
    """``velocity-study --campaign --passage``: the passage's train and EI from the store."""
    import json
    import subprocess
    import sys

    args = ["velocity-study", "--campaign", "demo-span", "--passage", "P2"]
    args += ["--store", str(small_demo.store), "--zeta", "0.02", "--speeds", "80", "100", "20"]
    r = subprocess.run(
        [sys.executable, "-m", "ballast", *args, "--json"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    f1 = next(m["f_Hz"] for m in small_demo.summary["modes"] if m["order"] == 1)
    assert abs(out["f1_Hz"] / f1 - 1) < F_TOL  # the updated beam's f1 is the identified one
    assert out["L_v_m"] == 15.0  # the freight wagons
    assert out["curves"][0]["speed_kmh"] == [80.0, 100.0]
