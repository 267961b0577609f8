"""miniSEED: gaps, overlaps, rates, unknown streams, timing flags; chain offsets."""

import numpy as np
import pytest

from pipeline.ingest.miniseed import read_miniseed
from pipeline.ingest.qa import chain_offsets, rate_findings
from pipeline.ingest.records import IngestError
from pipeline.synth.formats import write_miniseed

T0 = 1_620_802_800_000_000_000
SENSORS = {"XX.C1.01.HNZ": ("A1", 4e5), "XX.C1.02.HNZ": ("A2", 4e5)}
RNG = np.random.default_rng(3)
COUNTS = RNG.integers(-5000, 5000, 3000).astype(np.int32)


def test_round_trip_is_sample_exact(tmp_path):
    path = write_miniseed(
        tmp_path / "a.mseed", [("XX.C1.01.HNZ", T0, 200.0, COUNTS)], timing_quality=87
    )
    (s,) = read_miniseed(path, SENSORS).streams
    np.testing.assert_array_equal(s.raw, COUNTS)
    np.testing.assert_array_equal(s.t_ns, T0 + 5_000_000 * np.arange(3000))
    np.testing.assert_allclose(s.value, COUNTS / 4e5)
    assert (
        s.meta["timing_quality_min"] == 87 and s.meta["clock_locked_records"] == s.meta["records"]
    )


def test_gap_is_kept_not_filled(tmp_path):
    path = write_miniseed(
        tmp_path / "a.mseed",
        [
            ("XX.C1.01.HNZ", T0, 200.0, COUNTS[:1000]),
            ("XX.C1.01.HNZ", T0 + 5_000_000 * 1040, 200.0, COUNTS[1040:]),
        ],
    )
    r = read_miniseed(path, SENSORS)
    (s,) = r.streams
    assert len(s) == 3000 - 40
    (gap,) = [f for f in r.findings if f.check == "gap"]
    assert gap.value == 40
    assert s.t_ns[1000] - s.t_ns[999] == 41 * 5_000_000


def test_identical_overlap_is_merged(tmp_path):
    path = write_miniseed(
        tmp_path / "a.mseed",
        [
            ("XX.C1.01.HNZ", T0, 200.0, COUNTS[:1200]),
            ("XX.C1.01.HNZ", T0 + 5_000_000 * 1000, 200.0, COUNTS[1000:]),
        ],
    )
    r = read_miniseed(path, SENSORS)
    np.testing.assert_array_equal(r.streams[0].raw, COUNTS)
    assert [f.value for f in r.findings if f.check == "overlap"] == [200]


def test_conflicting_overlap_is_an_error(tmp_path):
    other = COUNTS.copy()
    other[1100] += 1
    path = write_miniseed(
        tmp_path / "a.mseed",
        [
            ("XX.C1.01.HNZ", T0, 200.0, COUNTS[:1200]),
            ("XX.C1.01.HNZ", T0 + 5_000_000 * 1000, 200.0, other[1000:]),
        ],
    )
    with pytest.raises(
        IngestError, match=r"a\.mseed: XX\.C1\.01\.HNZ: overlap of 200 samples .* differ"
    ):
        read_miniseed(path, SENSORS)


def test_unknown_stream_is_an_error(tmp_path):
    path = write_miniseed(tmp_path / "a.mseed", [("XX.C9.01.HNZ", T0, 200.0, COUNTS)])
    with pytest.raises(
        IngestError, match=r"\['XX\.C9\.01\.HNZ'\] have no sensor in campaign\.toml"
    ):
        read_miniseed(path, SENSORS)


def test_lost_clock_lock_is_reported(tmp_path):
    path = write_miniseed(
        tmp_path / "a.mseed",
        [("XX.C1.01.HNZ", T0, 200.0, COUNTS)],
        clock_locked=False,
        timing_quality=40,
    )
    r = read_miniseed(path, SENSORS)
    checks = {f.check: f for f in r.findings}
    assert checks["clock_lock"].value == r.streams[0].meta["records"]
    assert checks["timing_quality"].value == 40


def test_rate_off_nominal_and_sub_sample_chain_offset(tmp_path):
    a = write_miniseed(tmp_path / "a.mseed", [("XX.C1.01.HNZ", T0, 200.0, COUNTS)])
    b = write_miniseed(tmp_path / "b.mseed", [("XX.C2.01.HNZ", T0 + 1_234_000, 199.99, COUNTS)])
    sensors = {**SENSORS, "XX.C2.01.HNZ": ("B1", 4e5)}
    d = write_miniseed(tmp_path / "d.mseed", [("XX.C1.02.HNZ", T0, 200.0, COUNTS)])
    c = [s for path in (a, b, d) for s in read_miniseed(path, sensors).streams]
    (rate,) = rate_findings(c, "accel")
    assert (
        rate.stream == "XX.C2.01.HNZ" and rate.severity == "error" and "199.99 Hz" in rate.message
    )
    (offset,) = chain_offsets(c)
    assert offset.value == pytest.approx(1.234) and "0.25 samples" in offset.message
    assert c[1].t0_ns == T0 + 1_234_000  # never snapped to the grid


def test_empty_and_garbage_files(tmp_path):
    empty = tmp_path / "e.mseed"
    empty.write_bytes(b"")
    with pytest.raises(IngestError, match="empty"):
        read_miniseed(empty, SENSORS)
    junk = tmp_path / "j.mseed"
    junk.write_bytes(b"not seismic data at all" * 40)
    with pytest.raises(IngestError, match=r"j\.mseed"):
        read_miniseed(junk, SENSORS)
