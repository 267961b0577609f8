"""The committed track reference set (tests/track_reference/data, made by generate.py from the
independent FE code fe.py: continuous track over a deck on bearings, real axles, modal damping,
white + 1/f laser noise): it reads through the product's own ingest, its truth files parse, and
the generator still writes what is committed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.physics.effects import get_effect
from pipeline.signal.passage import campaign_record
from tests.track_reference import generate

DATA = Path(__file__).resolve().parent / "data"
CASE_DIRS = [DATA / name for name in sorted(generate.CASES)]


def test_every_case_is_committed():
    missing = [p.name for p in CASE_DIRS if not (p / "truth.json").is_file()]
    assert not missing, f"run python -m tests.track_reference.generate; missing: {missing}"


def test_the_data_stay_small():
    files = [p for p in DATA.rglob("*") if p.is_file()]
    sizes = {str(p.relative_to(DATA)): p.stat().st_size for p in files}
    assert max(sizes.values()) < 1_000_000, max(sizes, key=sizes.get)
    assert sum(sizes.values()) < 10_500_000


@pytest.mark.parametrize("folder", CASE_DIRS, ids=[p.name for p in CASE_DIRS])
def test_case_reads_and_its_truth_parses(folder):
    truth = json.loads((folder / "truth.json").read_text())
    case = generate.CASES[folder.name]
    assert truth["case"] == folder.name and truth["seed"] == case.seed
    assert set(truth["hidden_effects"]) == set(case.hidden)
    assert "axle_loads" in truth["hidden_effects"]
    for name in truth["hidden_effects"]:
        get_effect(name)
    for key in truth["params"]:
        owner, param = key.split(".", 1)
        if owner != "base":
            assert param in [p.name for p in get_effect(owner).params], key
    campaign = read_campaign(folder / "campaign")
    assert campaign.manifest.campaign.id == truth["campaign"]
    assert campaign.manifest.trains[generate.TRAIN_NAME].weights_known
    rec = campaign_record(campaign, "P1")
    assert len(rec.t_s) == truth["passage"]["samples"]
    assert rec.fs_hz == 1000.0
    # the generator's own entry time sits on the reader's time axis
    t_entry = truth["params"]["base.t_entry_s"]
    assert truth["passage"]["t_front_at_x0_ns"] - rec.t0_ns == round(t_entry * 1e9)
    assert rec.entry_guess_s() > t_entry
    assert rec.w_m.min() < -0.8 * truth["passage"]["peak_noise_free_mm"] * 1e-3
    assert 1.0e-6 < rec.noise_std_m < 4.0e-6
    if case.ambient:
        ids = {s.sensor_id for s in campaign.streams if s.sensor_id.startswith("A")}
        assert len(ids) == 14
        assert truth["ambient"]["modes"][0]["f_Hz"] < 8.59
    if (folder / "w_true.npy").exists():
        w = np.load(folder / "w_true.npy")
        assert w.shape == rec.w_m.shape
        resid = rec.w_m - w - truth["params"]["base.offset_m"]
        assert abs(np.median(resid[:1000])) < 1.0e-6
        assert np.std(resid) < 5e-6


def test_the_noise_and_writer_regenerate_the_committed_codes():
    """From the committed noise-free record and the seed, the generator's noise and code
    quantization give the codes the product's CSV reader recovers (float32 storage of w may
    flip a code)."""
    case = generate.CASES["damping_2"]
    w = np.load(DATA / case.name / "w_true.npy").astype(float)
    codes = generate.laser_codes(case, w, np.random.default_rng(case.seed))
    streams = {s.sensor_id: s for s in read_campaign(DATA / case.name / "campaign").streams}
    raw = np.stack([streams[laser["id"]].raw for laser in generate.LASERS], axis=1)
    assert raw.shape == codes.shape
    diff = np.abs(raw.astype(np.int64) - codes)
    assert diff.max() <= 1 and np.mean(diff > 0) < 1e-3


def test_the_fe_generator_is_unchanged():
    """Short coarse runs (8 elements, 0.5 ms, 2.5 s: damping + bearings, sprung bodies, moving
    masses) equal the ones generate.py committed in data/guard.json."""
    guard = json.loads((DATA / "guard.json").read_text())
    assert set(guard) == set(generate.GUARD_PHYSICS)
    for name, physics in generate.GUARD_PHYSICS.items():
        w = generate.noise_free(physics, generate.GUARD_SAMPLES)[::10]
        assert np.abs(w).max() > 1e-4, name
        np.testing.assert_allclose(w, guard[name], rtol=0, atol=1e-11, err_msg=name)


@pytest.mark.slow
def test_a_full_case_regenerates():
    """The committed noise-free record of one case is what the FE code gives today."""
    case = generate.CASES["damping_2"]
    stored = np.load(DATA / case.name / "w_true.npy")
    w = generate.noise_free(case.physics, len(stored))
    np.testing.assert_allclose(w, stored, rtol=0, atol=1e-9)
