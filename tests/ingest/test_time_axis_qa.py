"""QA errors, with the samples held back, for records whose time axis is wrong: rows in
reverse order, repeated rows, a declared rate that disagrees with the data's, a cut miniSEED
record; and a comma-separated export read as such."""

from pathlib import Path

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.sensortool import JITTER_LIMIT_MS, read_sensortool
from pipeline.synth.formats import write_miniseed, write_sensortool
from tests.support.campaigns import T0, tiny_signals

LASERS = {1: ("L1", 50.0), 2: ("L2", 50.0)}


def _split(path: Path) -> tuple[list[str], list[str]]:
    lines = path.read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if "Epoch time" in ln) + 1
    return lines[:at], lines[at:]


def _errors(result) -> dict[str, str]:
    return {f.check: f.message for f in result.findings if f.severity == "error"}


@pytest.fixture
def csv(tmp_path) -> Path:
    return write_sensortool(tmp_path / "p.csv", tiny_signals(2500, 1), t0_ns=T0, jitter_ms=0.8)


def test_a_clean_export_has_no_time_error(csv):
    r = read_sensortool(csv, LASERS)
    assert _errors(r) == {}
    assert all(np.isfinite(s.value).all() for s in r.streams)


def test_rows_in_reverse_order_are_an_error_and_held_back(csv):
    head, rows = _split(csv)
    csv.write_text("\n".join(head + rows[::-1]) + "\n")
    r = read_sensortool(csv, LASERS)
    assert "time_backwards" in _errors(r)
    for s in r.streams:
        assert np.isnan(s.value).all() and set(s.status) == {"time_backwards"}
        assert (s.raw > 0).all()  # the codes are kept (lossless), only held back


def test_repeated_rows_are_an_error_and_left_out(csv):
    head, rows = _split(csv)
    csv.write_text("\n".join(head + rows + rows) + "\n")
    r = read_sensortool(csv, LASERS)
    assert "repeated_rows" in _errors(r)
    assert [len(s) for s in r.streams] == [len(rows)] * 2  # not a record twice as long
    assert max(f.value for f in r.findings if f.check == "epoch_jitter") < JITTER_LIMIT_MS


def test_a_declared_rate_twice_the_data_rate_is_an_error(csv):
    csv.write_text(csv.read_text().replace("Measuring rate;1 kHz", "Measuring rate;2 kHz"))
    r = read_sensortool(csv, LASERS)
    assert "declared_rate" in _errors(r)
    assert "2000 Hz" in _errors(r)["declared_rate"]
    assert all(np.isnan(s.value).all() for s in r.streams)


def test_a_spliced_block_off_the_axis_is_held_back(csv):
    head, rows = _split(csv)
    swapped = rows[:1000] + rows[1100:1200] + rows[1000:1100] + rows[1200:]
    csv.write_text("\n".join(head + swapped) + "\n")
    r = read_sensortool(csv, LASERS)
    errors = _errors(r)
    assert "time_backwards" in errors and "epoch_off_axis" in errors
    s = r.streams[0]
    held = s.status == "off_time_axis"
    assert held.sum() == 200 and held[1000:1200].all() and np.isnan(s.value[held]).all()
    assert np.isfinite(s.value[~held]).all()


def test_a_comma_separated_export_with_decimal_points_is_read(tmp_path):
    d = tiny_signals(2500, 1)
    semi = write_sensortool(tmp_path / "a.csv", d, t0_ns=T0, jitter_ms=0.8)
    comma = write_sensortool(
        tmp_path / "b.csv", d, t0_ns=T0, jitter_ms=0.8, sep=",", decimal_comma=False
    )
    a, b = read_sensortool(semi, LASERS), read_sensortool(comma, LASERS)
    assert _errors(b) == {}
    for x, y in zip(a.streams, b.streams, strict=True):
        np.testing.assert_array_equal(x.t_ns, y.t_ns)
        np.testing.assert_array_equal(x.value, y.value)


def test_a_cut_minised_record_is_a_qa_error_naming_the_offset(tmp_path):
    counts = np.random.default_rng(0).integers(-2000, 2000, 4000).astype(np.int32)
    path = write_miniseed(tmp_path / "a.mseed", [("XX.C1.01.HNZ", 0, 200.0, counts)])
    whole = path.read_bytes()
    from pipeline.ingest.miniseed import read_miniseed, record_headers

    last = record_headers(whole, "a")[-1]
    sensors = {"XX.C1.01.HNZ": ("A1", 1.0)}
    for keep in (20, 300):  # under and over a fixed header (48 bytes) of the last record
        path.write_bytes(whole[: last.offset + keep])
        r = read_miniseed(path, sensors)
        f = next(f for f in r.findings if f.check == "truncated_record")
        assert f.severity == "error" and f"byte offset {last.offset}" in f.message
        assert len(r.streams[0]) == 4000 - last.n_samples


def test_a_link_out_of_the_campaign_folder_is_refused(tiny_campaign, tmp_path):
    outside = tmp_path / "elsewhere.mseed"
    outside.write_bytes((tiny_campaign / "accel" / "C1.mseed").read_bytes())
    (tiny_campaign / "accel" / "extra.mseed").symlink_to(outside)
    c = read_campaign(tiny_campaign)
    f = next(f for f in c.findings if f.check == "outside_folder")
    assert f.severity == "error" and f.stream == "accel/extra.mseed"
    assert "accel/extra.mseed" not in {x.path for x in c.files}
