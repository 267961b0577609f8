"""A small campaign folder written with the format writers of pipeline.synth (a fixture)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.synth.formats import laser_codes, write_cbox, write_miniseed, write_sensortool

T0 = 1_620_819_065_000_000_000  # 2021-05-12T11:31:05Z
ACCEL_T0 = 1_620_802_800_000_000_000  # 07:00:00Z

MANIFEST = """\
[campaign]
id = "tiny"
structure = "test"
timezone = "Europe/Rome"

[bridge]
span_m = 20.0
mass_per_length_kg_m = 28000.0

[[accelerometers]]
id = "A1"
nslc = "XX.C1.01.HNZ"
x_m = 10.0
y_m = -2.0
sensitivity_counts_per_ms2 = 4.0e5

[[accelerometers]]
id = "A2"
nslc = "XX.C2.01.HNZ"
x_m = 10.0
y_m = 2.0
sensitivity_counts_per_ms2 = 4.0e5

[[lasers]]
id = "L1"
channel = 1
x_m = 10.0
range_mm = 50

[[lasers]]
id = "L2"
channel = 2
x_m = 10.0
range_mm = 50

[[passages]]
id = "P1"
laser_files = ["laser/p1.cbox.bin"]
speed_kmh = 100.0
train = "t"

[[passages]]
id = "P2"
laser_files = ["laser/p2.csv"]
speed_kmh = 90.0
train = "t"

[trains.t]
vehicles = [{ length_m = 20.0, axle_offsets_m = [2.0, 18.0], axle_loads_kN = [100, 100], repeat = 3 }]
"""


def tiny_signals(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    dip = -0.8 * np.exp(-(((t - 0.6 * t[-1]) / 0.3) ** 2))
    return [25.0 + dip + rng.normal(0, 0.002, n) for _ in range(2)]


@pytest.fixture
def tiny_campaign(tmp_path: Path) -> Path:
    """The tiny campaign in a new folder ``tiny`` under the test's ``tmp_path``."""
    return write_tiny_campaign(tmp_path)


def write_tiny_campaign(parent: Path) -> Path:
    """Write the tiny campaign (two laser passages, two accelerometer chains) to
    ``parent/tiny``; returns that folder."""
    folder = parent / "tiny"
    (folder / "laser").mkdir(parents=True)
    (folder / "accel").mkdir()
    (folder / "campaign.toml").write_text(MANIFEST)
    d1 = tiny_signals(3000)
    write_cbox(
        folder / "laser" / "p1.cbox.bin",
        np.stack([laser_codes(d) for d in d1], axis=1),
        t0_ns=T0,
        counter0=4_000_000_000,
        prefix=b"\x13\x37\x00",
    )
    write_sensortool(
        folder / "laser" / "p2.csv",
        tiny_signals(2500, 1),
        t0_ns=T0 + 3_600_000_000_000,
        jitter_ms=0.8,
    )
    rng = np.random.default_rng(2)
    for chain, offset_ns in (("C1", 0), ("C2", 1_500_000)):
        counts = rng.integers(-2000, 2000, 4000).astype(np.int32)
        write_miniseed(
            folder / "accel" / f"{chain}.mseed",
            [(f"XX.{chain}.01.HNZ", ACCEL_T0 + offset_ns, 200.0, counts)],
        )
    return folder
