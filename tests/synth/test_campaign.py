"""The synthetic campaign: real formats that our readers take back exactly, and a truth that
matches what is in the files."""

import json

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.cbox import parse_utc_ns
from pipeline.ingest.records import datetime_ns
from pipeline.synth.campaign import PassageSpec, SynthSpec, write_synthetic_campaign


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    spec = SynthSpec(
        ambient_minutes=2.0,
        passages=(
            PassageSpec("P1", 110.0),
            PassageSpec("P2", 96.0, fmt="csv"),
            PassageSpec(
                "P3",
                80.0,
                train="freight-unknown",
                effects=(("bridge_damping", {"zeta": 0.03}), ("load_scale", {"scale": 1.1})),
            ),
        ),
    )
    truth = write_synthetic_campaign(root / "camp", root / "truth.json", spec, seed=7)
    return root, truth, read_campaign(root / "camp")


def test_truth_lies_outside_and_matches_the_files(synthetic):
    root, truth, c = synthetic
    assert not list((root / "camp").rglob("*truth*"))
    assert json.loads((root / "truth.json").read_text()) == truth
    for pid, p in truth["passages"].items():
        streams = [s for s in c.streams if s.meta.get("passage") == pid]
        assert len(streams) == 2 and all(len(s) == p["samples"] for s in streams)
        start = next(q.start for q in c.manifest.passages if q.id == pid)
        assert streams[0].t0_ns == datetime_ns(start)
        d = np.mean([s.value for s in streams], axis=0)
        w = d - np.median(d[:2000])
        # the symmetric lasers' mean cancels the twist; 2 um noise over 2 lasers
        assert -w.min() * 1e3 == pytest.approx(p["peak_mm"], abs=0.005)
        entry = parse_utc_ns(p["t_front_at_x0_utc"], "")
        assert (entry - streams[0].t0_ns) / 1e9 == pytest.approx(p["t_entry_s_in_window"])
    assert not c.manifest.trains["freight-unknown"].weights_known
    assert not [f for f in c.findings if f.check == "window_coverage"]


def test_ambient_chains_carry_the_offset(synthetic):
    _, truth, c = synthetic
    accel = [s for s in c.streams if s.kind == "accel"]
    assert len(accel) == 14 and all(len(s) == 2 * 60 * 200 for s in accel)
    offset = next(f for f in c.findings if f.check == "chain_offset")
    assert offset.value == pytest.approx(truth["chain_offset_s"] * 1e3)
    assert {m["kind"] for m in truth["modes"]} == {"bending", "torsion"}
    # torsion shapes are opposite on the two rows, bending ones equal
    t1 = next(m for m in truth["modes"] if m["kind"] == "torsion" and m["order"] == 1)
    assert t1["shape"]["A14"] == pytest.approx(-t1["shape"]["A24"])


def test_refuses_to_overwrite_or_to_hide_the_truth_inside(tmp_path):
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "x").write_text("keep me")
    with pytest.raises(FileExistsError):
        write_synthetic_campaign(
            tmp_path / "c", tmp_path / "t.json", SynthSpec(ambient_minutes=0.1)
        )
    with pytest.raises(ValueError, match="outside"):
        write_synthetic_campaign(
            tmp_path / "d", tmp_path / "d" / "t.json", SynthSpec(ambient_minutes=0.1)
        )
    assert (tmp_path / "c" / "x").read_text() == "keep me"
