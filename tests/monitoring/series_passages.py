"""One train passage per campaign of the series (tests/track_reference/series.py), from the same
independent FE code (:mod:`tests.track_reference.fe`) and the track set's own writers
(:mod:`tests.track_reference.generate`): the campaign's structure on its day (the deck's EI at
its temperature, its bearings, its damping), the track set's train (``regional-2L7C``, 36
axles, 110 km/h) on the continuous rail, the ``pink`` laser noise.

    python -m tests.monitoring.series_passages            # writes passage_data/<name>/

Committed per campaign: ``passage_data/<name>/P1.csv`` (sensorTOOL CSV of the two lasers at
midspan), ``lasers.toml`` (the manifest's lasers, passage and train, appended to the series'
``campaign.toml`` by :func:`passage_campaign`) and ``truth.json``. Nothing from the product is
imported.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from tests.track_reference import fe, generate, series

ROOT = Path(__file__).resolve().parent / "passage_data"
SEED_OFFSET = 5000
"""The laser noise's seed is the campaign's seed plus this."""


def noise_free(c: series.Campaign) -> np.ndarray:
    """The FE's midspan deflection (m, up) at the record's samples, the campaign's structure."""
    physics = generate.Physics()
    t = np.arange(physics.samples()) / generate.FS_HZ
    return fe.simulate(c.structure(), physics.train(), t, physics.dt_s)


def manifest_fragment(n_samples: int) -> str:
    """The ``[[lasers]]``, ``[[passages]]`` and ``[trains]`` entries of the passage (TOML)."""
    lines = generate.laser_lines()
    t_end = generate.START_NS + round(n_samples * 1e9 / generate.FS_HZ)
    lines += [
        "[[passages]]",
        'id = "P1"',
        'laser_files = ["laser/P1.csv"]',
        f'start = "{generate.iso_ns(generate.START_NS)}"',
        f'end = "{generate.iso_ns(t_end)}"',
        f"speed_kmh = {generate.MANIFEST_SPEED_KMH}",
        'direction = "+x"',
        f'train = "{generate.TRAIN_NAME}"',
        "",
        f"[trains.{generate.TRAIN_NAME}]",
        "weights_known = true",
        "vehicles = [",
        *[f"  {generate.toml_str(v)}," for v in generate.TRAIN_VEHICLES],
        "]",
    ]
    return "\n".join(lines) + "\n"


def write_passage(c: series.Campaign, root: Path = ROOT, w: np.ndarray | None = None) -> dict:
    """Write the campaign's passage under ``root / c.name``; returns its truth. ``w``: the
    noise-free deflection (m) when it is already computed for this structure."""
    t0 = time.time()
    w = noise_free(c) if w is None else w
    case = generate.Case(c.name, noise="pink", seed=c.seed + SEED_OFFSET)
    rng = np.random.default_rng(case.seed)
    codes = generate.laser_codes(case, w, rng)
    folder = root / c.name
    folder.mkdir(parents=True, exist_ok=True)
    generate.write_csv(folder / "P1.csv", codes, generate.START_NS, rng)
    (folder / "lasers.toml").write_text(manifest_fragment(len(w)), encoding="utf-8")
    truth = {
        "campaign": series.campaign_id(c),
        "params": series.truth(c, {})["params"],
        "noise": {"name": "pink", "seed": case.seed},
        "peak_noise_free_mm": float(-w.min() * 1e3),
        "samples": len(w),
        "base.offset_m": generate.record_offset(codes, w, case),
        "base.t_entry_s": generate.T_ENTRY_S,
        "fe_s": round(time.time() - t0, 1),
    }
    (folder / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    return truth


def unchanged_pair_passages(pairs: list[tuple[series.Campaign, ...]], root: Path) -> None:
    """A passage for every campaign of the unchanged pairs (:func:`series.unchanged_pair`)
    under ``root``: one FE run of their shared state, each campaign's own noise seed."""
    cs = [c for pair in pairs for c in pair]
    if any(c.structure() != cs[0].structure() for c in cs):
        raise ValueError("the campaigns do not share one state")
    w = noise_free(cs[0])
    for c in cs:
        write_passage(c, root, w)


def passage_campaign(
    name: str, dest: Path, campaigns: Path = series.ROOT, passages: Path = ROOT
) -> Path:
    """The campaign ``name`` (under ``campaigns``) with its passage (under ``passages``): a
    copy of its folder under ``dest`` with ``laser/P1.csv`` and the lasers, passage and train
    in ``campaign.toml``."""
    folder = dest / name / "campaign"
    shutil.copytree(campaigns / name / "campaign", folder)
    (folder / "laser").mkdir()
    shutil.copyfile(passages / name / "P1.csv", folder / "laser" / "P1.csv")
    toml = folder / "campaign.toml"
    toml.write_text(toml.read_text() + "\n" + (passages / name / "lasers.toml").read_text())
    return folder


def main(argv: list[str] | None = None) -> None:
    names = argv if argv else [c.name for c in series.SERIES]
    for c in series.SERIES:
        if c.name in names:
            tr = write_passage(c)
            print(f"{c.name}: peak {tr['peak_noise_free_mm']:.4f} mm in {tr['fe_s']} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
