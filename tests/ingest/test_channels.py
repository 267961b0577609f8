"""Kinemetrics EVT (obspy's own test recordings, files we did not write) and SESAME ASCII."""

import shutil
from pathlib import Path

import numpy as np
import obspy
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.channels import read_obspy_channels, read_saf, write_saf
from pipeline.ingest.records import IngestError

EVT_DIR = Path(obspy.__file__).parent / "io" / "kinemetrics" / "tests" / "data"
EVT = sorted(EVT_DIR.glob("*.evt"))


@pytest.mark.skipif(not EVT, reason=f"obspy's EVT test files are not installed in {EVT_DIR}")
def test_evt_channels_map_through_the_manifest():
    path = EVT[0]
    st = obspy.read(str(path), format="KINEMETRICS_EVT")
    sensors = {i: (f"E{i}", 2.0e5) for i in range(len(st))}
    r = read_obspy_channels(path, sensors)
    for tr, s in zip(st, r.streams, strict=True):
        np.testing.assert_array_equal(s.raw, tr.data.astype(np.int64))
        assert s.t0_ns == tr.stats.starttime.ns and s.fs_hz == tr.stats.sampling_rate
        np.testing.assert_allclose(s.value, tr.data / 2.0e5)
    with pytest.raises(IngestError, match=r"channel\(s\) \[.*\] have no sensor in campaign\.toml"):
        read_obspy_channels(path, {0: ("E0", 1.0)})


def test_saf_round_trip_and_errors(tmp_path):
    counts = np.random.default_rng(1).integers(-3000, 3000, (3, 800))
    t0 = 1_620_802_800_123_456_789
    path = write_saf(tmp_path / "a.saf", t0, 200.0, counts)
    r = read_saf(path, {0: ("V", 4e5), 1: ("N", 4e5), 2: ("E", 4e5)})
    for c, s in enumerate(r.streams):
        np.testing.assert_array_equal(s.raw, counts[c])
        np.testing.assert_array_equal(s.t_ns, t0 + 5_000_000 * np.arange(800))
    text = path.read_text().replace("NDAT = 800", "NDAT = 801")
    path.write_text(text)
    with pytest.raises(IngestError, match="NDAT = 801 but the file has 800 rows"):
        read_saf(path, {0: ("V", 1.0), 1: ("N", 1.0), 2: ("E", 1.0)})
    path.write_text("not saf\n")
    with pytest.raises(IngestError, match="line 1: expected 'SESAME ASCII"):
        read_saf(path, {0: ("V", 1.0)})


def test_campaign_with_a_saf_file(tiny_campaign):
    counts = np.random.default_rng(2).integers(-100, 100, (3, 400))
    write_saf(tiny_campaign / "accel" / "s.saf", 1_620_802_800_000_000_000, 200.0, counts)
    toml = tiny_campaign / "campaign.toml"
    extra = "".join(
        f'\n[[accelerometers]]\nid = "S{c}"\nfile = "accel/s.saf"\nchannel = {c}\nx_m = 5.0\n'
        "sensitivity_counts_per_ms2 = 1.0e5\n"
        for c in range(3)
    )
    toml.write_text(toml.read_text() + extra)
    c = read_campaign(tiny_campaign)
    saf = [s for s in c.streams if s.source == "accel/s.saf"]
    assert [s.sensor_id for s in saf] == ["S0", "S1", "S2"]
    assert {f.kind for f in c.files} >= {"saf", "miniseed"}
    shutil.move(tiny_campaign / "accel" / "s.saf", tiny_campaign / "s.saf")
    with pytest.raises(
        IngestError, match=r"name file\(s\) \['accel/s.saf'\] that are not in accel/"
    ):
        read_campaign(tiny_campaign)
