"""A corpus of broken campaigns, made from a good one by small edits (tests/cli/test_bad_input.py).

Each case is ``(break, expected)``: ``break(folder)`` edits a copy of a campaign folder in place
and ``expected`` is text the refusal must contain (the file or key it names). The edits are
written against a :class:`Layout` that says where things are in the campaign being broken, so
the same corpus runs on the tiny fixture (tests/support/campaigns.py) and on the sample campaign.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

Break = Callable[[Path], None]


@dataclass(frozen=True)
class Layout:
    """Where a campaign keeps what the corpus edits: file names and exact manifest lines."""

    campaign_id: str
    csv: str  # a SensorTool CSV laser file, relative to the folder
    csv_passage: int  # index of the passage that reads it
    cbox: str  # a C-Box binary file
    mseed: str  # a miniSEED file
    speed: str  # the first passage's speed line
    train: str  # the first passage's train line, and the train's name
    train_name: str
    channel2: str  # the second laser's channel line
    laser_range: str
    accel_position: tuple[str, str]  # the first accelerometer's x and y lines, x moved off
    sensitivity: str
    axle_loads: str  # the first vehicle's axle-load line, and the same with one axle missing
    one_axle_missing: str
    window_edit: tuple[str, str]  # an edit that leaves the first passage a half window
    accel_ids: tuple[str, str]  # the first two accelerometers' ids
    first_nslc: str  # the first accelerometer's channel

    @property
    def sidecar(self) -> str:
        return self.cbox.removesuffix(".bin") + ".json"


TINY = Layout(
    campaign_id="tiny",
    csv="laser/p2.csv",
    csv_passage=1,
    cbox="laser/p1.cbox.bin",
    mseed="accel/C1.mseed",
    speed="speed_kmh = 100.0",
    train='train = "t"',
    train_name="t",
    channel2="channel = 2",
    laser_range="range_mm = 50",
    accel_position=("x_m = 10.0\ny_m = -2.0", "x_m = 99.0\ny_m = -2.0"),
    sensitivity="sensitivity_counts_per_ms2 = 4.0e5",
    axle_loads="axle_loads_kN = [100, 100]",
    one_axle_missing="axle_loads_kN = [100]",
    window_edit=('train = "t"', 'train = "t"\nstart = 2021-05-12T11:31:05Z'),
    accel_ids=("A1", "A2"),
    first_nslc="XX.C1.01.HNZ",
)

SAMPLE = Layout(
    campaign_id="sample-campaign",
    csv="laser/run_2021-05-12_12-31-12.csv",
    csv_passage=1,
    cbox="laser/run_2021-05-12_11-31-05.cbox.bin",
    mseed="accel/BRC1_20210512T070000.mseed",
    speed="speed_kmh = 110.0",
    train='train = "regional-2L7C"',
    train_name="regional-2L7C",
    channel2="channel = 2",
    laser_range="range_mm = 50",
    accel_position=("x_m = 0.0000\ny_m = -2.0", "x_m = 99.0\ny_m = -2.0"),
    sensitivity="sensitivity_counts_per_ms2 = 400000.0",
    axle_loads="axle_loads_kN = [200.0, 200.0, 200.0, 200.0]",
    one_axle_missing="axle_loads_kN = [200.0, 200.0, 200.0]",
    window_edit=('end = "2021-05-12T11:31:18Z"\n', ""),
    accel_ids=("A11", "A12"),
    first_nslc="XX.BRC1.01.HNZ",
)


def sub(old: str, new: str, rel: str = "campaign.toml") -> Break:
    def f(folder: Path) -> None:
        p = folder / rel
        text = p.read_text()
        assert old in text, (old, rel)
        p.write_text(text.replace(old, new, 1))

    return f


def write(rel: str, data: bytes) -> Break:
    def f(folder: Path) -> None:
        (folder / rel).write_bytes(data)

    return f


def csv_line(rel: str, k: int, fn: Callable[[str], str]) -> Break:
    """Edit line ``k`` after the CSV's header line (0: the header itself)."""

    def f(folder: Path) -> None:
        p = folder / rel
        lines = p.read_text().splitlines()
        at = next(i for i, ln in enumerate(lines) if "Epoch time" in ln)
        lines[at + k] = fn(lines[at + k])
        p.write_text("\n".join(lines) + "\n")

    return f


def link_out(rel: str) -> Break:
    """Replace a file by a symbolic link to a copy outside the campaign folder."""

    def f(folder: Path) -> None:
        p = folder / rel
        outside = folder.parent / ("outside-" + p.name)
        outside.write_bytes(p.read_bytes())
        p.unlink()
        p.symlink_to(outside)

    return f


def sidecar(rel: str, key: str, value) -> Break:
    def f(folder: Path) -> None:
        p = folder / rel
        d = json.loads(p.read_text())
        d[key] = value
        p.write_text(json.dumps(d))

    return f


def append(text: str, rel: str = "campaign.toml") -> Break:
    def f(folder: Path) -> None:
        p = folder / rel
        p.write_text(p.read_text() + text)

    return f


def orphan_file(c: Layout) -> Break:
    """A second copy of a miniSEED file whose channel no sensor of the manifest names."""

    def f(folder: Path) -> None:
        mseed = folder / c.mseed
        shutil.copy(mseed, mseed.with_name("orphan-" + mseed.name))
        sub(f'nslc = "{c.first_nslc}"', 'nslc = "XX.C7.01.HNZ"')(folder)

    return f


def corpus(c: Layout) -> dict[str, tuple[Break, str]]:
    """The cases for a campaign laid out as ``c``: ``{name: (break, expected text)}``."""
    csv_key = f"passages[{c.csv_passage}].laser_files[0]"
    vehicle = f"trains.{c.train_name}.vehicles[0].axle_loads_kN"
    return {
        "toml_syntax": (sub("[bridge]", "[bridge"), "campaign.toml"),
        "no_campaign_id": (sub(f'id = "{c.campaign_id}"\n', ""), "campaign.id"),
        "bad_campaign_id": (sub(f'id = "{c.campaign_id}"', 'id = "ti ny/.."'), "campaign.id"),
        "unknown_top_key": (sub("[bridge]", "colour = 1\n[bridge]"), "colour"),
        "bad_timezone": (
            sub('timezone = "Europe/Rome"', 'timezone = "Mars/Olympus"'),
            "campaign.timezone",
        ),
        "missing_laser_file": (sub(f'"{c.csv}"', '"laser/p3.csv"'), csv_key),
        "absolute_laser_path": (sub(f'"{c.csv}"', '"/etc/hostname"'), csv_key),
        "laser_link_out": (link_out(c.csv), csv_key),
        "speed_negative": (sub(c.speed, "speed_kmh = -100.0"), "passages[0].speed_kmh"),
        "speed_nan": (sub(c.speed, "speed_kmh = nan"), "passages[0].speed_kmh"),
        "speed_1e308": (sub(c.speed, "speed_kmh = 1e308"), "passages[0].speed_kmh"),
        "speed_string": (sub(c.speed, 'speed_kmh = "fast"'), "passages[0].speed_kmh"),
        "train_undefined": (sub(c.train, 'train = "u"'), "passages[0].train"),
        "laser_file_twice": (sub(f'"{c.csv}"]', f'"{c.cbox}"]'), c.cbox),
        "laser_channel_twice": (sub(c.channel2, "channel = 1"), "lasers[0].channel"),
        "laser_range": (sub(c.laser_range, "range_mm = 33"), "lasers[0].range_mm"),
        "accel_off_span": (
            sub(*c.accel_position),
            "accelerometers[0].x_m",
        ),
        "sensitivity_zero": (
            sub(c.sensitivity, "sensitivity_counts_per_ms2 = 0"),
            "accelerometers[0].sensitivity_counts_per_ms2",
        ),
        "axle_count": (sub(c.axle_loads, c.one_axle_missing), vehicle),
        "window_only_start": (sub(*c.window_edit), "passages[0]"),
        "csv_no_epoch": (csv_line(c.csv, 0, lambda s: s.replace("Epoch", "Epok")), c.csv),
        "csv_cells": (csv_line(c.csv, 5, lambda s: s + ";1,0"), f"{c.csv}: line"),
        "csv_epoch_text": (csv_line(c.csv, 9, lambda s: s.replace(";", ";x", 1)), f"{c.csv}: line"),
        "csv_not_utf8": (
            write(c.csv, b"Epoch time (ms);Distance1 (mm)\n\xff\xfe1;2\n"),
            f"{c.csv}: not UTF-8",
        ),
        "csv_missing_column": (csv_line(c.csv, 0, lambda s: s.rsplit(";", 1)[0]), c.csv),
        "csv_empty": (write(c.csv, b""), f"{c.csv}: the file is empty"),
        "cbox_empty": (write(c.cbox, b""), c.cbox),
        "cbox_garbage": (write(c.cbox, b"\x00" * 999), c.cbox),
        "sidecar_not_json": (write(c.sidecar, b"{fs_hz: 1000"), c.sidecar),
        "sidecar_bad_rate": (sidecar(c.sidecar, "fs_hz", -1000), c.sidecar),
        "mseed_garbage": (write(c.mseed, b"\x01" * 4096), c.mseed),
        "mseed_empty": (write(c.mseed, b""), c.mseed),
        "accel_link_out": (link_out(c.mseed), "have no data"),
        "laser_path_outside": (
            sub(f'"{c.csv}"', '"../outside.csv"'),
            f"{csv_key}: expected a path inside the campaign folder",
        ),
        "duplicate_sensor_id": (
            sub(f'id = "{c.accel_ids[1]}"', f'id = "{c.accel_ids[0]}"'),
            f"expected ids unique in the campaign, found '{c.accel_ids[0]}' 2 times",
        ),
        "sensor_without_data": (
            append(
                '\n[[accelerometers]]\nid = "A9"\nnslc = "XX.C9.01.HNZ"\nx_m = 1.0\n'
                "sensitivity_counts_per_ms2 = 1.0\n"
            ),
            "accelerometers ['A9'] have no data",
        ),
        "channel_without_sensor": (orphan_file(c), "have no sensor in campaign.toml"),
        "unknown_bridge_key": (
            sub("[bridge]\n", "[bridge]\nspan_ft = 3\n"),
            "bridge.span_ft: expected no such key",
        ),
    }
