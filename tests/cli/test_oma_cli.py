"""``ballast oma`` and ``ballast update-beam`` on ../shared/data/sample-campaign (files written by
an independent FE code) with the automatic SSI settings, and the paper's preset."""

import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline.oma.ssi import mac
from storage.delta import Store
from tests.conftest import SHARED_DATA

needs_sample = pytest.mark.skipif(
    not (SHARED_DATA / "sample-campaign").is_dir(),
    reason=f"shared test data not found at {SHARED_DATA}",
)


def run(*args):
    r = subprocess.run(
        [sys.executable, "-m", "ballast", *args], capture_output=True, text=True, timeout=600
    )
    return r


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    assert (
        run("ingest", str(SHARED_DATA / "sample-campaign"), "--store", str(store)).returncode == 0
    )
    r = run("oma", "sample-campaign", "--store", str(store), "--json")
    assert r.returncode == 0, r.stderr
    truth = json.loads((SHARED_DATA / "sample-campaign.truth.json").read_text())
    return store, json.loads(r.stdout), truth


@needs_sample
def test_truth_modes_within_a_fifth_of_a_percent_and_classified(identified):
    _, out, truth = identified
    assert set(out) >= {"campaign", "modes", "settings", "findings"}
    assert out["findings"] == []
    settings = out["settings"]
    assert settings["preset"] == "auto"
    assert [c["name"] for c in settings["choices"]] == ["decimate", "i", "max_order", "n_blocks"]
    assert all(c["source"] == "auto" and c["reason"] for c in settings["choices"])
    modes = out["modes"]
    assert [m["f_Hz"] for m in modes] == sorted(m["f_Hz"] for m in modes)
    assert len(modes) == len(truth["modes"]) == 4
    for t in truth["modes"]:
        m = min(modes, key=lambda m: abs(m["f_Hz"] - t["f_Hz"]))
        assert m["f_Hz"] == pytest.approx(t["f_Hz"], rel=2e-3)
        assert m["zeta"] == pytest.approx(t["zeta"], rel=0.25)
        assert (m["kind"], m["order"]) == (t["kind"], t["order"])
        ids = sorted(t["shape"])
        assert (
            mac(np.array([m["shape"][k] for k in ids]), np.array([t["shape"][k] for k in ids]))
            > 0.98
        )
        assert set(m) >= {"f_Hz", "f_std_Hz", "zeta", "zeta_std", "kind", "order", "mpc", "shape"}
        assert max(m["shape"].values(), key=abs) == 1.0
    macs = np.array(out["mac_matrix"])
    np.testing.assert_allclose(np.diag(macs), 1.0)
    assert macs[0, 1] < 0.05  # the close bending-torsion pair is two modes, nearly orthogonal
    # the chain offset is corrected before the shapes are formed
    assert out["chain_delays_s"]["A21"] == pytest.approx(truth["chain_offset_s"])


@needs_sample
def test_update_beam_and_tables(identified):
    store, _, truth = identified
    r = run("update-beam", "sample-campaign", "--store", str(store), "--json", "--modes", "1")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out) >= {"campaign", "EI_Nm2", "EI_std_Nm2", "f_theo_Hz", "mac", "modes_used"}
    assert out["EI_Nm2"] == pytest.approx(truth["structure"]["EI"], rel=0.01)
    assert out["f_theo_Hz"][0] == pytest.approx(out["f_exp_Hz"][0], rel=1e-9)
    assert out["mac"][0] > 0.99
    s = Store(store)
    assert s.read("modes").num_rows == 4 and s.read("beam_updates").num_rows == 1
    assert s.read("poles").num_rows > 20
    again = run("oma", "sample-campaign", "--store", str(store))
    assert again.returncode == 0 and s.read("modes").num_rows == 4  # idempotent
    assert "i = " in again.stdout and "(auto: lowest frequency of interest" in again.stdout


@needs_sample
def test_paper_preset_and_given_settings(identified):
    store, _, truth = identified
    r = run("oma", "sample-campaign", "--store", str(store), "--preset", "paper", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    s = out["settings"]
    assert (s["i"], s["max_order"], s["n_blocks"], s["rate_Hz"]) == (7, 20, 70, 100.0)
    # i = 7 spans 0.6 periods of the first modes: the close torsion mode's damping comes out
    # far too high (docs/oma.md), which the automatic settings above do not do
    torsion = next(m for m in out["modes"] if (m["kind"], m["order"]) == ("torsion", 1))
    true = next(m for m in truth["modes"] if (m["kind"], m["order"]) == ("torsion", 1))
    assert torsion["zeta"] > 1.3 * true["zeta"]
    r = run("oma", "sample-campaign", "--store", str(store), "--preset", "paper", "--i", "15")
    assert r.returncode == 0, r.stderr
    assert "i=15, n<=20" in r.stdout and "i = 15 (given)" in r.stdout


def test_unknown_campaign_is_a_clear_error(tmp_path):
    r = run("oma", "nope", "--store", str(tmp_path))
    assert r.returncode == 2 and "has not been ingested" in r.stderr


def test_rate_mismatch_and_short_record_are_refused(tiny_campaign, tmp_path):
    from pipeline.synth.formats import write_miniseed

    counts = np.random.default_rng(0).integers(-2000, 2000, 4000).astype(np.int32)
    write_miniseed(
        tiny_campaign / "accel" / "C2.mseed",
        [("XX.C2.01.HNZ", 1_620_802_800_001_500_000, 199.99, counts)],
    )
    store = tmp_path / "s"
    assert run("ingest", str(tiny_campaign), "--store", str(store)).returncode == 0
    r = run("oma", "tiny", "--store", str(store))
    assert (
        r.returncode == 2
        and "sensor(s) ['A2'] sample at [199.99] Hz, the others at 200.0 Hz" in r.stderr
    )
    write_miniseed(
        tiny_campaign / "accel" / "C2.mseed",
        [("XX.C2.01.HNZ", 1_620_802_800_001_500_000, 200.0, counts)],
    )
    assert run("ingest", str(tiny_campaign), "--store", str(store)).returncode == 0
    r = run("oma", "tiny", "--store", str(store), "--preset", "paper")
    assert (
        r.returncode == 2
        and "The 'max_order' parameter of SSICov must be <= n_ch * i = 14" in r.stderr
    )
    r = run("oma", "tiny", "--store", str(store))  # automatic: noise, so a finding, not a bare 0
    assert r.returncode == 0, r.stderr
    assert "0 modes" in r.stdout and "warning: oma: no_modes: no mode identified" in r.stdout
    r = run("oma", "tiny", "--store", str(store), "--preset", "paper", "--order", "10")
    assert (
        r.returncode == 2
        and "the record has 4000 samples" in r.stderr
        and "need at least" in r.stderr
    )
