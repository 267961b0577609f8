"""../shared/data/sample-campaign, written by an independent FE code, read as the field would."""

import json

import numpy as np
import obspy
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.cbox import parse_utc_ns


@pytest.fixture(scope="module")
def sample(request):
    from tests.conftest import SHARED_DATA

    folder = SHARED_DATA / "sample-campaign"
    if not folder.is_dir():
        pytest.skip(f"shared test data not found at {folder}")
    truth = json.loads((SHARED_DATA / "sample-campaign.truth.json").read_text())
    return folder, read_campaign(folder), truth


def laser_w(campaign, passage):
    streams = [s for s in campaign.streams if s.kind == "laser" and s.meta["passage"] == passage]
    assert {s.sensor_id for s in streams} == {"L3", "L6"}
    d = np.mean([s.value for s in streams], axis=0)
    t = streams[0].t_ns
    p = next(p for p in campaign.manifest.passages if p.id == passage)
    quiet = (t >= int(p.start.timestamp() * 1e9)) & (
        t < int(p.start.timestamp() * 1e9) + 2_000_000_000
    )
    return d - np.median(d[quiet])


def test_p1_capture(sample):
    _, c, truth = sample
    p1 = [s for s in c.streams if s.meta.get("passage") == "P1"]
    assert all(len(s) == truth["passages"]["P1"]["samples"] == 13130 for s in p1)
    skipped = [f for f in c.findings if f.check == "skipped_bytes"]
    assert len(skipped) == 1 and skipped[0].value == 2 and "byte offset 0" in skipped[0].message
    assert p1[0].t0_ns == parse_utc_ns("2021-05-12T11:31:05.000Z", "")


def test_p2_export(sample):
    _, c, truth = sample
    p2 = [s for s in c.streams if s.meta.get("passage") == "P2"]
    assert all(len(s) == truth["passages"]["P2"]["samples"] == 14170 for s in p2)
    assert p2[0].t0_ns == parse_utc_ns("2021-05-12T12:31:12Z", "")
    local = next(f for f in c.findings if f.check == "local_time")
    assert local.severity == "info" and abs(local.value) < 0.01


@pytest.mark.parametrize("passage", ["P1", "P2"])
def test_mean_displacement_minimum(sample, passage):
    _, c, _ = sample
    assert laser_w(c, passage).min() * 1e3 == pytest.approx(-1.05, abs=0.01)


def test_chain_offset_measured_not_snapped(sample):
    _, c, truth = sample
    f = next(f for f in c.findings if f.check == "chain_offset")
    assert f.stream == "BRC2" and f.value == pytest.approx(truth["chain_offset_s"] * 1e3, abs=1e-9)
    assert "0.30 samples" in f.message
    a21 = next(s for s in c.streams if s.sensor_id == "A21")
    a11 = next(s for s in c.streams if s.sensor_id == "A11")
    assert a21.t0_ns - a11.t0_ns == 1_500_000


def test_accel_streams_match_headers(sample):
    folder, c, _ = sample
    for path in sorted((folder / "accel").glob("*.mseed")):
        for tr in obspy.read(str(path), headonly=True):
            s = next(s for s in c.streams if s.stream_id == tr.id)
            assert len(s) == tr.stats.npts == 120000
            assert s.t0_ns == tr.stats.starttime.ns
            assert s.t_ns[-1] == tr.stats.endtime.ns
            assert s.meta["timing_quality_min"] == 100
            assert s.meta["clock_locked_records"] == s.meta["records"]
    assert len([s for s in c.streams if s.kind == "accel"]) == 14
    assert not [f for f in c.findings if f.severity == "error"]
