"""C-Box/2A captures: round trips, the flaws of a TCP capture, and fuzzing."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.ingest.cbox import parse_cbox, read_cbox
from pipeline.ingest.optoncdt import code_to_mm, decode
from pipeline.ingest.records import IngestError
from pipeline.synth.formats import cbox_bytes, write_cbox

T0 = 1_620_819_065_000_000_000
LASERS = {1: ("L1", 50.0), 2: ("L2", 50.0)}


def codes(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.integers(643, 64878, size=(n, 2)).astype(np.uint32)


def test_round_trip_is_sample_exact(tmp_path):
    c = codes(1234)
    path = write_cbox(tmp_path / "a.cbox.bin", c, t0_ns=T0, counter0=17)
    r = read_cbox(path, LASERS)
    assert [s.sensor_id for s in r.streams] == ["L1", "L2"]
    for j, s in enumerate(r.streams):
        np.testing.assert_array_equal(s.raw, c[:, j])
        np.testing.assert_array_equal(s.t_ns, T0 + 1_000_000 * np.arange(1234))
        np.testing.assert_array_equal(s.value, code_to_mm(c[:, j], 50.0) / 1e3)
        assert set(s.status) == {"ok"}
    assert r.findings == []


def test_garbage_prefix_is_skipped_and_reported(tmp_path):
    path = write_cbox(
        tmp_path / "a.cbox.bin", codes(50), t0_ns=T0, counter0=5, prefix=b"\x01\x02SAE"
    )
    r = read_cbox(path, LASERS)
    (f,) = r.findings
    assert f.check == "skipped_bytes" and f.value == 5 and "byte offset 0" in f.message
    assert len(r.streams[0]) == 50


def test_truncated_end_keeps_whole_frames(tmp_path):
    path = write_cbox(tmp_path / "a.cbox.bin", codes(50), t0_ns=T0, counter0=5, truncate=13)
    r = read_cbox(path, LASERS)
    (f,) = r.findings
    assert f.check == "truncated_packet" and f.value == 13
    # 13 bytes cut from the last 10-frame packet (8 bytes per frame): 8 whole frames remain
    assert len(r.streams[0]) == 48


def test_counter_gap_and_wrap(tmp_path):
    c = codes(60)
    path = write_cbox(tmp_path / "a.cbox.bin", c, t0_ns=T0, counter0=2**32 - 25, gaps={30: 7})
    r = read_cbox(path, LASERS)
    checks = {f.check: f for f in r.findings}
    assert checks["counter_gap"].value == 7
    assert checks["counter_wrap"].value == 1
    t = r.streams[0].t_ns
    assert np.all(np.diff(t) > 0)
    assert (t[30] - t[29]) == 8 * 1_000_000
    np.testing.assert_array_equal(r.streams[1].raw, c[:, 1])


def test_error_codes_become_nan_with_status():
    raw = np.array([643, 100, 65000, 70000, 262076, 262082, 262079, 1 << 20 | 700])
    d, status = decode(raw, 50.0)
    assert list(status) == [
        "ok",
        "reserve",
        "reserve",
        "out_of_range",
        "no_target",
        "laser_off",
        "error_262079",
        "bad_padding",
    ]
    assert np.isfinite(d[:3]).all() and np.isnan(d[3:]).all()
    assert d[0] == pytest.approx((643 * 102 / 65520 - 1) * 50 / 100 / 1e3)


def test_sidecar_that_disagrees_with_the_frame_size(tmp_path):
    path = write_cbox(tmp_path / "a.cbox.bin", codes(20), t0_ns=T0, counter0=0)
    side = path.with_name("a.cbox.json")
    d = json.loads(side.read_text())
    d["values"] = ["S1", "S2", "S3"]
    side.write_text(json.dumps(d))
    with pytest.raises(
        IngestError,
        match=r"a\.cbox\.json: values lists 3 values per frame .* byte offset 0 .* 8 bytes per frame",
    ):
        read_cbox(path, LASERS)


def test_sidecar_range_must_match_the_manifest(tmp_path):
    path = write_cbox(tmp_path / "a.cbox.bin", codes(20), t0_ns=T0, counter0=0, range_mm=25.0)
    with pytest.raises(
        IngestError,
        match=r"sensors\.S1\.range_mm is 25 mm but the manifest's laser 'L1' says range_mm = 50",
    ):
        read_cbox(path, LASERS)


def test_missing_sidecar_and_empty_file(tmp_path):
    path = write_cbox(tmp_path / "a.cbox.bin", codes(20), t0_ns=T0, counter0=0)
    path.write_bytes(b"")
    with pytest.raises(IngestError, match="empty"):
        read_cbox(path, LASERS)
    path.with_name("a.cbox.json").unlink()
    with pytest.raises(IngestError, match=r"no sidecar a\.cbox\.json"):
        read_cbox(path, LASERS)


@settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=4000))
def test_fuzz_random_bytes_only_raise_the_documented_error(data):
    try:
        cap = parse_cbox(data, 2)
    except IngestError:
        return
    assert cap.frames.shape[1] == 2 and len(cap.counters) == len(cap.frames)


@settings(max_examples=300, deadline=2000)
@given(st.data())
def test_fuzz_mutated_captures(data):
    blob = bytearray(cbox_bytes(codes(40, 1), 99))
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(blob) - 1))
        blob[i] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(blob)))
    try:
        cap = parse_cbox(bytes(blob[:cut]), 2)
    except IngestError:
        return
    # a mutated frame count may swallow the following packets' bytes as frames, no more
    assert len(cap.counters) == len(cap.frames) <= cut // 8
