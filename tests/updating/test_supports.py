"""``update-beam`` with supports that are not pinned: the modes of a beam on elastic bearings
(or with rotational restraint) from an independent Hermite finite-element eigen-analysis
(tests/support/elastic_beam.py), the ambient record in miniSEED through ingest and SSI-COV."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.oma.identify import identify_modes
from pipeline.updating.beam import update_beam
from pipeline.updating.supports import assess_supports, support_findings
from stages.beam import ModeMismatch, update_beam_from_modes
from stages.beam import update_beam as beam_stage
from storage.delta import Store
from storage.raw import campaign_manifest, write_campaign
from storage.results import identified_bending, oma_input, write_modes
from tests.support.cli import run_ballast
from tests.support.elastic_beam import EI, MASS, SPAN, hermite_modes, write_ambient_campaign

X = np.array([SPAN * k / 6 for k in range(7)])


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """One store with two campaigns identified (5 minutes, SSI i = 15, n <= 30): ``bearings``
    (5e9 N/m per support) and ``pinned``."""
    tmp = tmp_path_factory.mktemp("supports")
    s = Store(tmp / "store")
    for cid, k in (("bearings", 5e9), ("pinned", None)):
        folder = write_ambient_campaign(tmp / cid, cid, hermite_modes(k), minutes=5, seed=1)
        write_campaign(s, read_campaign(folder))
        d = oma_input(s, cid)
        result = identify_modes(d.y, d.fs, d.ids, d.y_m, d.delays_s, i=15, max_order=30)
        write_modes(s, cid, result, d.ingest_hash)
    return s


def _at_sensors(k=None, k_theta=0.0):
    f, x, w = hermite_modes(k, k_theta)
    return f, [np.interp(X, x, wn) for wn in w]


def test_independent_fe_gives_the_reported_frequencies():
    f_pin, _, _ = hermite_modes(None)
    f_5, _, _ = hermite_modes(5e9)
    assert f_pin[0] == pytest.approx(8.610, abs=1e-3) and f_pin[1] / f_pin[0] == pytest.approx(4)
    assert f_5[0] == pytest.approx(8.08, abs=5e-3)  # the 8.61 -> 8.08 Hz
    assert f_5[1] / f_5[0] == pytest.approx(3.302, abs=2e-3)  # bearings LOWER f2/f1


def test_bearings_campaign_is_not_refused_and_the_finding_names_elastic_bearings(store):
    result = beam_stage(store, "bearings")
    latest, stage = result.input_hash, result.stage
    # mode 2 (MAC 0.77 with the pinned sine) is left out, EI comes from mode 1: 12 % low
    assert stage.update.modes_used == [1]
    assert stage.update.EI_Nm2 == pytest.approx(0.88 * EI, rel=0.01)
    checks = {c.order: c for c in stage.supports.checks}
    assert checks[2].verdict == "supports" and checks[2].mac_pinned == pytest.approx(0.77, abs=0.02)
    assert checks[1].support_amplitude == pytest.approx(0.096, abs=0.01)
    assert checks[2].support_amplitude == pytest.approx(0.66, abs=0.03)
    assert stage.supports.verdict == "elastic_bearings"
    assert stage.supports.ratio == pytest.approx(3.302, abs=0.02)
    by_check = {f.check: f for f in stage.findings}
    assert set(by_check) == {"beam_mode_shape", "support_conditions"}
    msg = by_check["support_conditions"].message
    assert "elastic bearings" in msg and "f2/f1 = 3.3" in msg and "from mode(s) [1]" in msg
    assert "takes the bearings' softness as the beam's" in msg
    assert "elastic_bearings.compliance_m_N" in msg
    # the suggested compliance and the bearing beam's EI: the truth's within 3 %
    fit = stage.supports.fits[0]
    assert (fit.kind, fit.source) == ("elastic_bearings", "f2/f1")
    assert fit.value == pytest.approx(1 / 5e9, rel=0.03)
    assert fit.EI_Nm2 == pytest.approx(EI, rel=0.01)
    qa = [r for r in store.read("qa").to_pylist() if r["campaign"] == "bearings"]
    mine = [r for r in qa if r["input_hash"] == latest]
    assert {r["check"] for r in mine} == {"beam_mode_shape", "support_conditions"}
    assert all(r["run_id"] and r["code_version"] and r["created_at"] for r in mine)
    rows = [r for r in store.read("beam_updates").to_pylist() if r["campaign"] == "bearings"]
    assert json.loads(rows[-1]["modes_used"]) == [1]


def test_cli_text_and_json_show_the_finding(store):
    root = str(store.root)
    r = run_ballast("update-beam", "bearings", "--store", root, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["modes_used"] == [1] and out["supports"]["verdict"] == "elastic_bearings"
    assert [f["check"] for f in out["findings"]] == ["beam_mode_shape", "support_conditions"]
    assert [c["verdict"] for c in out["mode_checks"]] == ["pinned", "supports"]
    r = run_ballast("update-beam", "bearings", "--store", root)
    assert r.returncode == 0, r.stderr
    assert "warning: supports: support_conditions: supports not pinned?" in r.stdout


def test_pinned_campaign_gives_what_it_gave_before(store):
    before = store.read("qa").num_rows
    _, bending = identified_bending(store, "pinned")
    stage = beam_stage(store, "pinned").stage
    old = update_beam(  # what update_beam_from_modes computed before supports were assessed
        [m["f_Hz"] for m in bending],
        span_m=SPAN,
        mass_kg_m=MASS,
        modes=[m["order"] for m in bending],
        f_std_Hz=[m["f_std_Hz"] for m in bending],
    )
    assert stage.update.EI_Nm2 == old.EI_Nm2 and stage.update.EI_std_Nm2 == old.EI_std_Nm2
    assert stage.update.modes_used == [1, 2] and stage.findings == []
    assert stage.supports.verdict == "pinned" and store.read("qa").num_rows == before
    assert stage.update.EI_Nm2 == pytest.approx(EI, rel=0.01)


def test_a_misnumbered_mode_is_still_kept_out(store):
    _, bending = identified_bending(store, "pinned")
    manifest = campaign_manifest(store, "pinned")
    first, second = bending
    # mode 1 missed: mode 2 numbered first -> nothing left to fit, a clear refusal
    with pytest.raises(ModeMismatch, match=r"closest to sin\(2 pi x / L\)"):
        update_beam_from_modes(manifest, [{**second, "order": 1}], "pinned")
    # a mode 3 numbered 2 (its shape is symmetric): left out with a finding, EI from mode 1
    mode3 = {**first, "order": 2, "f_Hz": 9 * first["f_Hz"]}
    stage = update_beam_from_modes(manifest, [first, mode3], "pinned")
    assert stage.update.modes_used == [1]
    (f,) = [f for f in stage.findings if f.check == "beam_mode_shape"]
    assert "not bending mode 2 of a beam on elastic bearings" in f.message
    assert "may have missed a mode" in f.message


@pytest.mark.parametrize(
    ("k", "k_theta", "verdict", "ratio"),
    [
        (1e10, 0.0, "elastic_bearings", 3.618),
        (None, 1e9, "rotational_restraint", 3.913),
        (None, 1e10, "rotational_restraint", 3.443),
    ],
)
def test_verdict_and_starting_value_from_exact_shapes(k, k_theta, verdict, ratio):
    f, shapes = _at_sensors(k, k_theta)
    a = assess_supports(
        [1, 2], f, shapes, [X, X], span_m=SPAN, mass_kg_m=MASS, f_std_Hz=[0.01, 0.01]
    )
    assert a.verdict == verdict and a.ratio == pytest.approx(ratio, abs=2e-3)
    assert a.use() == [0]  # mode 2 is not the same pinned beam's: EI from mode 1
    fit = a.fits[0]
    assert fit.EI_Nm2 == pytest.approx(EI, rel=0.005)
    truth = 1 / k if verdict == "elastic_bearings" else k_theta
    assert fit.value == pytest.approx(truth, rel=0.05)
    (s,) = [x for x in support_findings(a, 1.2e11, [1]) if x.check == "support_conditions"]
    assert verdict.replace("_", " ").split()[0] in s.message
