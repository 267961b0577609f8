"""The committed reference data set (tests/reference/data, made by generate.py from the
independent FE code fe.py): it reads through the pipeline's own ingest, its truth files parse,
and the generator still writes what is committed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.physics.effects import get_effect
from pipeline.signal.passage import campaign_record
from pipeline.synth.formats import laser_codes
from tests.reference import generate

DATA = Path(__file__).resolve().parent / "data"
#: The FE cases of generate.py (other codes may commit cases of their own beside them).
CASE_DIRS = [DATA / name for name in sorted(generate.CASES)]
OUTSIDE_LIBRARY = {"gap_support"}


def test_every_case_is_committed():
    missing = [p.name for p in CASE_DIRS if not (p / "truth.json").is_file()]
    assert not missing, f"run python -m tests.reference.generate; missing: {missing}"


def test_the_data_stay_small():
    files = [p for p in DATA.rglob("*") if p.is_file()]
    sizes = {str(p.relative_to(DATA)): p.stat().st_size for p in files}
    assert max(sizes.values()) < 1_000_000, max(sizes, key=sizes.get)
    assert sum(sizes.values()) < 10_000_000


@pytest.mark.parametrize("folder", CASE_DIRS, ids=[p.name for p in CASE_DIRS])
def test_case_reads_and_its_truth_parses(folder):
    truth = json.loads((folder / "truth.json").read_text())
    case = generate.CASES[folder.name]
    assert truth["case"] == folder.name and truth["seed"] == case.seed
    assert set(truth["hidden_effects"]) == set(case.hidden)
    for name in truth["hidden_effects"]:
        if name not in OUTSIDE_LIBRARY:
            get_effect(name)
    for key in truth["params"]:
        owner = key.split(".", 1)[0]
        if owner != "base":
            assert key.split(".", 1)[1] in [p.name for p in get_effect(owner).params], key
    campaign = read_campaign(folder / "campaign")
    assert campaign.manifest.campaign.id == truth["campaign"]
    rec = campaign_record(campaign, "P1")
    assert len(rec.t_s) == truth["passage"]["samples"]
    assert rec.fs_hz == 1000.0
    # the entry time is on the record's axis; the train reaches the lasers after it
    t_entry = truth["params"]["base.t_entry_s"]
    assert abs(t_entry - generate.T_ENTRY_S) < 1e-3
    assert rec.entry_guess_s() > t_entry
    assert rec.w_m.min() < -0.7 * truth["passage"]["peak_noise_free_mm"] * 1e-3
    if case.ambient:
        ids = {s.sensor_id for s in campaign.streams if s.sensor_id.startswith("A")}
        assert len(ids) == 14
        assert truth["ambient"]["modes"][0]["f_Hz"] < 8.6


def test_the_noise_and_writer_regenerate_the_committed_codes():
    """From the committed noise-free record and the seed, the generator's noise and code
    quantization give the committed C-Box codes (float32 storage of w may flip a code)."""
    case = generate.CASES["damping_2"]
    w = np.load(DATA / case.name / "w_true.npy").astype(float)
    rng = np.random.default_rng(case.seed)
    d_mm = generate.laser_readings_mm(case, w, rng)
    codes = np.stack([laser_codes(d) for d in d_mm], axis=1).astype(np.int64)
    streams = {s.sensor_id: s for s in read_campaign(DATA / case.name / "campaign").streams}
    raw = np.stack([streams[laser["id"]].raw for laser in generate.LASERS], axis=1)
    assert raw.shape == codes.shape
    diff = np.abs(raw.astype(np.int64) - codes)
    assert diff.max() <= 1 and np.mean(diff > 0) < 1e-3


def test_the_fe_generator_is_unchanged():
    """Short coarse runs of three cases (real axles + damping + bearings, sprung bodies, the
    gap) equal the ones generate.py committed in data/guard.json."""
    guard = json.loads((DATA / "guard.json").read_text())
    for name, physics in generate.GUARD_PHYSICS.items():
        w = generate.noise_free(physics, generate.GUARD_SAMPLES)[::10]
        np.testing.assert_allclose(w, guard[name], rtol=0, atol=1e-11, err_msg=name)


@pytest.mark.slow
def test_a_full_case_regenerates():
    """The committed noise-free record of one case is what the FE code gives today."""
    case = generate.CASES["damping_2"]
    stored = np.load(DATA / case.name / "w_true.npy")
    w = generate.noise_free(case.physics, len(stored))
    np.testing.assert_allclose(w, stored, rtol=0, atol=1e-9)
