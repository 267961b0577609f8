"""Flaws found in review, each pinned: what changed inputs, wraps, decimal marks, duplicates and
odd values must do."""

import shutil

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.cbox import parse_utc_ns, read_cbox
from pipeline.ingest.miniseed import read_miniseed
from pipeline.ingest.records import IngestError
from pipeline.ingest.sensortool import read_sensortool
from pipeline.synth.formats import laser_codes, write_cbox, write_miniseed
from schemas.campaign import ManifestError, load_manifest
from storage.delta import Store
from storage.raw import write_campaign

T0 = 1_620_819_065_000_000_000
LASERS = {1: ("L1", 50.0), 2: ("L2", 50.0)}


def test_an_edited_manifest_is_a_new_version(tiny_campaign, tmp_path):
    store = Store(tmp_path / "s")
    write_campaign(store, read_campaign(tiny_campaign))
    v = store.version("accel")
    toml = tiny_campaign / "campaign.toml"
    toml.write_text(
        toml.read_text().replace(
            "sensitivity_counts_per_ms2 = 4.0e5", "sensitivity_counts_per_ms2 = 2.0e5", 1
        )
    )
    out = write_campaign(store, read_campaign(tiny_campaign))
    assert out.written["accel"] == 8000 and store.version("accel") == v + 2


def test_counter_wrap_just_after_counter0(tmp_path):
    codes = np.full((30, 2), 30000, np.uint32)
    path = write_cbox(tmp_path / "a.cbox.bin", codes, t0_ns=T0, counter0=2**32 - 100)
    d = path.with_name("a.cbox.json")
    d.write_text(d.read_text().replace(f'"counter0": {2**32 - 100}', '"counter0": 0'))
    # frames carry counters 2^32 - 100 ...: 100 frames before counter0 = 0, not 49.7 days after
    s = read_cbox(path, LASERS).streams[0]
    assert s.t0_ns == T0 - 100 * 1_000_000


def test_decimal_comma_when_the_epoch_has_no_fraction(tmp_path):
    p = tmp_path / "x.csv"
    rows = [f"{1620822672000 + k};24,{99689 + k:05d};25,00000" for k in range(10)]
    p.write_text(
        "Measuring rate;1 kHz\n\nEpoch time (ms);Distance1 (mm);Distance2 (mm)\n" + "\n".join(rows)
    )
    s = read_sensortool(p, LASERS).streams[0]
    assert np.all(s.status == "ok") and s.value[0] == pytest.approx(24.99689e-3)
    assert s.t0_ns == 1620822672000 * 1_000_000  # exact: no float rounding of 1.6e18 ns


def test_numeric_error_code_in_a_csv_cell(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text(
        "Measuring rate;1 kHz\n\nEpoch time (ms);Distance1 (mm);Distance2 (mm)\n"
        "1620822672000;262076;25,0\n1620822672001;24,5;25,0\n"
    )
    s = read_sensortool(p, LASERS).streams[0]
    assert s.status[0] == "no_target" and np.isnan(s.value[0]) and s.status[1] == "ok"


def test_data_with_no_sensor_is_refused(tmp_path):
    codes = np.stack([laser_codes(np.full(20, 25.0))] * 2, axis=1)
    path = write_cbox(tmp_path / "a.cbox.bin", codes, t0_ns=T0, counter0=0)
    with pytest.raises(IngestError, match=r"values \['S2'\] have no laser"):
        read_cbox(path, {1: ("L1", 50.0)})


def test_comma_fraction_in_a_time():
    assert parse_utc_ns("2021-05-12T11:31:05,500Z", "") == T0 + 500_000_000


def test_contained_identical_record_and_duplicate_files(tmp_path, tiny_campaign):
    counts = np.arange(1000, dtype=np.int32)
    path = write_miniseed(
        tmp_path / "a.mseed",
        [
            ("XX.C1.01.HNZ", T0, 200.0, counts),
            ("XX.C1.01.HNZ", T0 + 400 * 5_000_000, 200.0, counts[400:500]),
        ],
    )
    (s,) = read_miniseed(path, {"XX.C1.01.HNZ": ("A1", 1.0)}).streams
    np.testing.assert_array_equal(s.raw, counts)
    shutil.copy(tiny_campaign / "accel" / "C1.mseed", tiny_campaign / "accel" / "C1-copy.mseed")
    c = read_campaign(tiny_campaign)
    a1 = [x for x in c.streams if x.sensor_id == "A1"]
    assert len(a1) == 1 and len(a1[0]) == 4000
    assert any(f.check == "overlap" and f.value == 4000 for f in c.findings)


@pytest.mark.parametrize(
    ("edit", "key"),
    [('id = "tiny"', "campaign.id"), ('timezone = "Europe/Rome"', "campaign.timezone")],
)
def test_odd_ids_and_zones_are_manifest_errors(tiny_campaign, edit, key):
    toml = tiny_campaign / "campaign.toml"
    bad = {"campaign.id": 'id = ".."', "campaign.timezone": 'timezone = "Europe"'}[key]
    toml.write_text(toml.read_text().replace(edit, bad))
    with pytest.raises(ManifestError) as info:
        load_manifest(tiny_campaign)
    assert [p.key for p in info.value.problems] == [key]


def test_merge_is_idempotent_with_nan(tmp_path):
    import pyarrow as pa

    from schemas.tables import RESULTS

    store = Store(tmp_path / "s")
    row = {
        "run_id": "r",
        "campaign": "c",
        "passage": None,
        "model_version": None,
        "input_hash": "h",
        "code_version": "0",
        "created_at": None,
        "stream": "s",
        "check": "x",
        "value": float("nan"),
        "unit": "",
        "severity": "info",
        "message": "m",
    }
    t = pa.Table.from_pylist([row], schema=RESULTS["qa"])
    assert store.merge("qa", t) == 1
    assert store.merge("qa", t) == 0
    two = pa.Table.from_pylist([row, {**row, "message": "m2"}], schema=RESULTS["qa"])
    assert store.merge("qa", two) == 1 and store.read("qa").num_rows == 2
