"""sensorTOOL CSV exports: separators, decimal marks, the epoch rule, bad cells, clock zones."""

import numpy as np
import pytest

from pipeline.ingest.records import IngestError
from pipeline.ingest.sensortool import read_sensortool
from pipeline.synth.formats import write_sensortool

T0 = 1_620_822_672_000_000_000  # 2021-05-12T12:31:12Z
LASERS = {1: ("L1", 50.0), 2: ("L2", 50.0)}


def signals(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    codes = rng.integers(30000, 34000, size=(2, n))
    return [(c * 102 / 65520 - 1) * 50 / 100 for c in codes], codes


@pytest.mark.parametrize(("sep", "comma"), [(";", True), (";", False), ("\t", True), ("\t", False)])
def test_round_trip_any_separator_and_decimal_mark(tmp_path, sep, comma):
    d, codes = signals()
    path = write_sensortool(
        tmp_path / "x.csv", d, t0_ns=T0, sep=sep, decimal_comma=comma, jitter_ms=0.9
    )
    r = read_sensortool(path, LASERS, timezone="Europe/Rome")
    for j, s in enumerate(r.streams):
        np.testing.assert_array_equal(s.raw, codes[j])  # the code is recovered exactly
        np.testing.assert_allclose(s.value * 1e3, d[j], atol=5e-6)  # 5 decimals in the file
        # the epoch rule: jitter of +-0.9 ms averages out of t0 to well under a millisecond
        assert abs(s.t0_ns - T0) < 100_000
        np.testing.assert_array_equal(np.diff(s.t_ns), 1_000_000)


def test_error_words_blanks_and_junk_become_nan_with_status(tmp_path):
    d, _ = signals(50)
    cells = {(3, 0): "no target", (4, 0): "", (5, 1): "abc", (6, 1): "nan"}
    path = write_sensortool(tmp_path / "x.csv", d, t0_ns=T0, cells=cells)
    r = read_sensortool(path, LASERS)
    s1, s2 = r.streams
    assert (s1.status[3], s1.status[4], s2.status[5], s2.status[6]) == (
        "no_target",
        "empty",
        "not_numeric",
        "not_a_number",
    )
    assert np.isnan([s1.value[3], s1.value[4], s2.value[5], s2.value[6]]).all()
    assert np.count_nonzero(s1.status != "ok") == 2
    assert {f.check for f in r.findings} >= {"error_codes"}


def test_local_time_on_the_wrong_offset_is_a_finding_not_a_shift(tmp_path):
    d, _ = signals(100)
    path = write_sensortool(tmp_path / "x.csv", d, t0_ns=T0, clock_offset_h=-1.0)
    r = read_sensortool(path, LASERS, timezone="Europe/Rome")
    f = next(f for f in r.findings if f.check == "local_time")
    assert f.severity == "warning" and f.value == pytest.approx(-3600, abs=0.01)
    assert "-1.00 h" in f.message
    assert abs(r.streams[0].t0_ns - T0) < 1_000_000


def test_rate_from_the_epoch_when_the_preamble_has_none(tmp_path):
    d, _ = signals(500)
    path = write_sensortool(tmp_path / "x.csv", d, t0_ns=T0, fs_hz=500.0, rate_line=False)
    r = read_sensortool(path, LASERS)
    assert r.streams[0].fs_hz == pytest.approx(500.0, rel=1e-9)


def test_structural_errors_name_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("just;a;file\n1;2;3\n")
    with pytest.raises(IngestError, match=r"bad\.csv: no header row with an 'Epoch time \(ms\)'"):
        read_sensortool(bad, LASERS)
    d, _ = signals(5)
    path = write_sensortool(tmp_path / "x.csv", d, t0_ns=T0)
    lines = path.read_text().splitlines()
    lines[9] = lines[9] + ";extra"
    path.write_text("\n".join(lines))
    with pytest.raises(IngestError, match=r"x\.csv: line 10: 5 cells, the header has 4"):
        read_sensortool(path, LASERS)
    one = write_sensortool(tmp_path / "one.csv", d[:1], t0_ns=T0)
    with pytest.raises(IngestError, match=r"no column 'Distance2 \(mm\)' for laser 'L2'"):
        read_sensortool(one, LASERS)
    empty = tmp_path / "e.csv"
    empty.write_text("")
    with pytest.raises(IngestError, match="empty"):
        read_sensortool(empty, LASERS)
    renamed = tmp_path / "utc.csv"
    text = path.read_text()
    renamed.write_text(text.replace("Epoch time (ms)", "Epoch time (ms) UTC", 1))
    with pytest.raises(IngestError, match=r"utc\.csv: the header row has no cell 'Epoch time"):
        read_sensortool(renamed, LASERS)


def test_a_window_outside_the_record_is_flagged(tiny_campaign):
    from pipeline.ingest.campaign import read_campaign

    toml = tiny_campaign / "campaign.toml"
    toml.write_text(
        toml.read_text().replace(
            'laser_files = ["laser/p2.csv"]',
            'laser_files = ["laser/p2.csv"]\nstart = "2021-05-12T12:31:04Z"\nend = "2021-05-12T12:31:09Z"',
        )
    )
    c = read_campaign(tiny_campaign)
    (f,) = [f for f in c.findings if f.check == "window_coverage"]
    # the record runs 12:31:05.000 to 12:31:07.499: 1 s missing before, 1.501 s after
    assert f.severity == "warning" and f.value == pytest.approx(2.501, abs=1e-6)
