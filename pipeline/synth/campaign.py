"""A complete synthetic campaign folder in the real formats, with its truth beside it.

Ambient records of two chains of seven accelerometers (miniSEED, Steim2, GPS flags, a small
offset between the chains) over known bending and torsional modes, and laser records of train
passages simulated by the physics model with chosen effects switched on (C-Box captures or
sensorTOOL exports).  The passages are simulated on a finer grid than a fit uses (a quarter
of the default spacing), so a fit of the same model does not meet its own discretization.  The truth
(modes, shapes, effects and their values, entry times) is written outside the campaign folder.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.physics.assembly import Beam
from pipeline.physics.closed_forms import beam_frequency_hz
from pipeline.physics.model import BridgeCase, Model, default_dx
from pipeline.physics.paper import TRACK as TABLE3_TRACK
from pipeline.physics.trains import Train, clearing_time_s
from pipeline.synth.ambient import Mode, chain_records
from pipeline.synth.formats import (
    iso_utc,
    laser_codes,
    write_cbox,
    write_miniseed,
    write_sensortool,
)

TRAIN_TABLES = {
    "regional-2L7C": {
        "weights_known": True,
        "vehicles": [
            {
                "name": "loco",
                "length_m": 22.0,
                "axle_offsets_m": [2.5, 5.0, 17.0, 19.5],
                "axle_loads_kN": [200.0] * 4,
                "repeat": 2,
            },
            {
                "name": "car",
                "length_m": 22.0,
                "axle_offsets_m": [2.5, 5.0, 17.0, 19.5],
                "axle_loads_kN": [125.0] * 4,
                "repeat": 7,
            },
        ],
    },
    "freight-unknown": {
        "weights_known": False,
        "vehicles": [
            {
                "name": "loco",
                "length_m": 20.0,
                "axle_offsets_m": [3.0, 5.0, 15.0, 17.0],
                "axle_loads_kN": [200.0] * 4,
                "repeat": 1,
            },
            {
                "name": "wagon",
                "length_m": 15.0,
                "axle_offsets_m": [2.0, 13.0],
                "axle_loads_kN": [180.0] * 2,
                "repeat": 8,
            },
        ],
    },
}


@dataclass(frozen=True)
class PassageSpec:
    """A passage to simulate: speed, train, format, and the effects hidden in it."""

    id: str
    speed_kmh: float
    train: str = "regional-2L7C"
    fmt: str = "cbox"
    effects: tuple[tuple[str, dict[str, float]], ...] = (("bridge_damping", {"zeta": 0.02}),)
    true_speed_factor: float = 1.0
    lead_s: float = 3.0
    tail_s: float = 2.5


@dataclass(frozen=True)
class SynthSpec:
    """What the synthetic campaign holds."""

    campaign_id: str = "synthetic-span"
    span_m: float = 19.85
    mass_kg_m: float = 28015.0
    EI_Nm2: float = 1.3068e11
    track: Beam | None = TABLE3_TRACK
    torsion_Hz: tuple[float, float] = (9.0, 21.0)
    ambient_zeta: float = 0.012
    ambient_minutes: float = 20.0
    chain_offset_s: float = 0.0015
    accel_noise_ms2: float = 2e-5
    laser_noise_m: float = 2e-6
    twist_rad_per_m: float = 0.02
    passages: tuple[PassageSpec, ...] = field(
        default_factory=lambda: (
            PassageSpec("P1", 110.0),
            PassageSpec("P2", 96.0, fmt="csv"),
        )
    )
    start_ns: int = 1_620_802_800_000_000_000  # 2021-05-12T07:00:00Z

    def modes(self) -> list[Mode]:
        f = beam_frequency_hz(np.array([1, 2]), self.span_m, self.EI_Nm2, self.mass_kg_m)
        return sorted(
            [
                Mode("bending", 1, float(f[0]), self.ambient_zeta),
                Mode("bending", 2, float(f[1]), self.ambient_zeta),
                Mode("torsion", 1, self.torsion_Hz[0], 1.25 * self.ambient_zeta),
                Mode("torsion", 2, self.torsion_Hz[1], 1.25 * self.ambient_zeta),
            ],
            key=lambda m: m.f_Hz,
        )


def _sensors(span: float) -> list[dict]:
    out = []
    for c, y in ((1, -2.0), (2, 2.0)):
        for k in range(7):
            out.append(
                {
                    "id": f"A{c}{k + 1}",
                    "nslc": f"XX.BRC{c}.{k + 1:02d}.HNZ",
                    "x_m": round(span * k / 6, 4),
                    "y_m": y,
                    "chain": c - 1,
                }
            )
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, float) else str(v)


def simulate_passage(
    spec: SynthSpec, p: PassageSpec
) -> tuple[np.ndarray, np.ndarray, Model, float]:
    """A passage's true midspan deflection, on a grid four times as fine as the fit's default
    (the fit's Richardson step looks at twice as fine: the truth is on neither of its grids).

    Returns the time axis (s, 1 kHz, train front at x = 0 at ``p.lead_s``), the deflection (m),
    the model that made it and the true speed (m/s).
    """
    train = Train.from_manifest(p.train, TRAIN_TABLES[p.train])
    true_speed = p.speed_kmh / 3.6 * p.true_speed_factor
    case = BridgeCase(
        spec.span_m, spec.mass_kg_m, spec.EI_Nm2, train, true_speed, (spec.span_m / 2,), spec.track
    )
    model = Model(
        case, [(name, dict(vals)) for name, vals in p.effects], dx_m=default_dx(spec.span_m) / 4
    )
    t_clear = clearing_time_s(model.load_case().forces, true_speed, spec.span_m)
    n = round((p.lead_s + t_clear + p.tail_s) * 1000)
    t = np.arange(n) / 1000.0
    w = model.simulate(t, {"base.t_entry_s": p.lead_s})[0]
    return t, w, model, true_speed


def default_lasers(spec: SynthSpec) -> list[dict]:
    """The two lasers at midspan, 1.2 m either side of the centre line (manifest entries)."""
    return [
        {"id": "L3", "channel": 1, "x_m": spec.span_m / 2, "y_m": -1.2, "range_mm": 50, "sign": 1},
        {"id": "L6", "channel": 2, "x_m": spec.span_m / 2, "y_m": 1.2, "range_mm": 50, "sign": 1},
    ]


def laser_distances(
    spec: SynthSpec, lasers: list[dict], w_m: np.ndarray, rng: np.random.Generator
) -> list[np.ndarray]:
    """What each laser reads (mm): the deflection plus the twist at its ``y_m``, and noise."""
    d_ref = 25e-3
    out = []
    for laser in lasers:
        w_here = w_m + laser["y_m"] * spec.twist_rad_per_m * w_m
        d = d_ref + laser["sign"] * w_here + spec.laser_noise_m * rng.standard_normal(len(w_m))
        out.append(d * 1e3)
    return out


def write_synthetic_campaign(
    folder: str | Path,
    truth_path: str | Path,
    spec: SynthSpec | None = None,
    *,
    seed: int = 0,
) -> dict:
    """Write the campaign folder and its truth file; returns the truth.

    Parameters
    ----------
    folder : path
        The campaign folder to create (must not exist or be empty).
    truth_path : path
        Where the truth JSON goes; must lie outside ``folder``.
    spec : SynthSpec, optional
        What to simulate.
    seed : int
        Seed of every random draw (noise, excitation).

    Returns
    -------
    dict
        The truth, as written to ``truth_path``.
    """
    spec = spec or SynthSpec()
    folder, truth_path = Path(folder), Path(truth_path)
    _make_campaign_folder(folder, truth_path)
    rng = np.random.default_rng(seed)
    sensors = _sensors(spec.span_m)
    truth: dict = {
        "campaign": spec.campaign_id,
        "seed": seed,
        "structure": {"L": spec.span_m, "mass": spec.mass_kg_m, "EI": spec.EI_Nm2},
        "chain_offset_s": spec.chain_offset_s,
        "passages": {},
    }
    if spec.ambient_minutes > 0:
        _write_ambient(folder, spec, sensors, rng)
        truth["modes"] = _modes_truth(spec, sensors)
    lasers = default_lasers(spec)
    passages_toml = []
    t_passage = spec.start_ns + round(spec.ambient_minutes * 60e9) + _HOUR_NS
    for p in spec.passages:
        record, entry = _write_passage(folder, spec, p, lasers, t_passage, rng)
        truth["passages"][p.id] = record
        passages_toml.append(entry)
        t_passage += _HOUR_NS
    truth["model"] = {
        "laser_noise_m": spec.laser_noise_m,
        "twist_rad_per_m": spec.twist_rad_per_m,
        "ambient_zeta": spec.ambient_zeta,
    }
    (folder / "campaign.toml").write_text(_campaign_toml(spec, sensors, lasers, passages_toml))
    truth_path.parent.mkdir(parents=True, exist_ok=True)
    truth_path.write_text(json.dumps(truth, indent=1))
    return truth


_HOUR_NS = 3_600_000_000_000
"""One hour (ns): the passages follow the ambient record and each other at this spacing."""

_SENSITIVITY_COUNTS_PER_MS2 = 4.0e5
"""The accelerometers' sensitivity (counts per m/s^2)."""


def _make_campaign_folder(folder: Path, truth_path: Path) -> None:
    """Create ``folder`` with its ``accel`` and ``laser`` subfolders; refuse a non-empty
    ``folder`` or a ``truth_path`` inside it."""
    if truth_path.resolve().is_relative_to(folder.resolve()):
        raise ValueError("the truth file must lie outside the campaign folder")
    if folder.exists() and any(folder.iterdir()):
        raise FileExistsError(f"{folder} exists and is not empty")
    (folder / "accel").mkdir(parents=True, exist_ok=True)
    (folder / "laser").mkdir(exist_ok=True)


def _write_ambient(
    folder: Path, spec: SynthSpec, sensors: list[dict], rng: np.random.Generator
) -> None:
    """Write the two chains' ambient records (200 Hz, ``spec.ambient_minutes`` long) as
    ``accel/BRC1.mseed`` and ``accel/BRC2.mseed``, the second chain ``spec.chain_offset_s``
    (s) late."""
    n = round(spec.ambient_minutes * 60 * 200)
    acc = chain_records(
        spec.modes(),
        np.array([s["x_m"] for s in sensors]),
        np.array([s["y_m"] for s in sensors]),
        spec.span_m,
        fs_hz=200.0,
        n=n,
        offset_s=spec.chain_offset_s,
        chain_of=np.array([s["chain"] for s in sensors]),
        noise_ms2=spec.accel_noise_ms2,
        rng=rng,
    )
    counts = np.rint(acc * _SENSITIVITY_COUNTS_PER_MS2).astype(np.int32)
    for c in (0, 1):
        t0_ns = spec.start_ns + (round(spec.chain_offset_s * 1e9) if c else 0)
        traces = [
            (s["nslc"], t0_ns, 200.0, counts[i]) for i, s in enumerate(sensors) if s["chain"] == c
        ]
        write_miniseed(folder / "accel" / f"BRC{c + 1}.mseed", traces)


def _modes_truth(spec: SynthSpec, sensors: list[dict]) -> list[dict]:
    """The true modes (frequency in Hz, damping ratio) and their shapes at the sensors,
    scaled to a largest magnitude of one."""
    x = np.array([s["x_m"] for s in sensors])
    y = np.array([s["y_m"] for s in sensors])
    out = []
    for m in spec.modes():
        shape = m.shape(x, y, spec.span_m) / np.abs(m.shape(x, y, spec.span_m)).max()
        out.append(
            {
                "kind": m.kind,
                "order": m.order,
                "f_Hz": m.f_Hz,
                "zeta": m.zeta,
                "shape": {s["id"]: float(v) for s, v in zip(sensors, shape, strict=True)},
            }
        )
    return out


def _write_passage(
    folder: Path,
    spec: SynthSpec,
    p: PassageSpec,
    lasers: list[dict],
    t0_ns: int,
    rng: np.random.Generator,
) -> tuple[dict, dict]:
    """Simulate passage ``p`` and write its laser file, the record starting at ``t0_ns``
    (ns, UTC); returns its truth entry and its manifest entry."""
    t, w, model, true_speed = simulate_passage(spec, p)
    n = len(t)
    distances = laser_distances(spec, lasers, w, rng)
    rel = f"laser/{p.id}.{'cbox.bin' if p.fmt == 'cbox' else 'csv'}"
    _write_laser_file(folder / rel, p.fmt, distances, t0_ns, rng)
    truth = {
        "speed_kmh_true": true_speed * 3.6,
        "speed_kmh_manifest": p.speed_kmh,
        "t_front_at_x0_utc": iso_utc(t0_ns + round(p.lead_s * 1e9)),
        "t_entry_s_in_window": p.lead_s,
        "format": p.fmt,
        "samples": n,
        "effects": {name: dict(vals) for name, vals in p.effects},
        "speed_factor": p.true_speed_factor,
        "train": p.train,
        "weights_known": TRAIN_TABLES[p.train]["weights_known"],
        "dx_m": model.grid.h,
        "peak_mm": float(-w.min() * 1e3),
    }
    manifest = {
        "id": p.id,
        "laser_files": [rel],
        "start": iso_utc(t0_ns),
        "end": iso_utc(t0_ns + n * 1_000_000),
        "speed_kmh": p.speed_kmh,
        "direction": "+x",
        "train": p.train,
    }
    return truth, manifest


def _write_laser_file(
    path: Path, fmt: str, distances: list[np.ndarray], t0_ns: int, rng: np.random.Generator
) -> None:
    """Write the lasers' distances (mm, 1 kHz from ``t0_ns``, ns UTC) as a C-Box capture
    (``fmt == "cbox"``) or a sensorTOOL export."""
    if fmt == "cbox":
        codes = np.stack([laser_codes(d) for d in distances], axis=1)
        write_cbox(path, codes, t0_ns=t0_ns, counter0=int(rng.integers(0, 2**32)))
    else:
        codes = [laser_codes(d) for d in distances]
        mm = [(c * 102 / 65520 - 1) * 50 / 100 for c in codes]
        write_sensortool(path, mm, t0_ns=t0_ns, jitter_ms=0.8, rng=rng)


def _campaign_toml(
    spec: SynthSpec, sensors: list[dict], lasers: list[dict], passages: list[dict]
) -> str:
    """The campaign manifest: campaign, bridge, sensors, passages and trains."""
    lines = [
        "[campaign]",
        f'id = "{spec.campaign_id}"',
        'structure = "synthetic"',
        'timezone = "Europe/Rome"',
        "",
        "[bridge]",
        f"span_m = {spec.span_m}",
        f"mass_per_length_kg_m = {spec.mass_kg_m}",
        "",
    ]
    if spec.track is not None:
        lines += [
            "[bridge.track]",
            f"mass_per_length_kg_m = {spec.track.mass_kg_m}",
            f"EI_Nm2 = {spec.track.EI_Nm2}",
            "",
        ]
    if spec.ambient_minutes > 0:
        lines += _accelerometers_toml(sensors)
    if spec.passages:
        lines += _array_of_tables("lasers", lasers)
    lines += _array_of_tables("passages", passages)
    for name in sorted({p.train for p in spec.passages}):
        lines += _train_toml(name)
    return "\n".join(lines)


def _accelerometers_toml(sensors: list[dict]) -> list[str]:
    """The ``[[accelerometers]]`` entries, vertical, one per sensor."""
    lines = []
    for s in sensors:
        lines += [
            "[[accelerometers]]",
            f'id = "{s["id"]}"',
            f'nslc = "{s["nslc"]}"',
            f"x_m = {s['x_m']}",
            f"y_m = {s['y_m']}",
            'direction = "z"',
            f"sensitivity_counts_per_ms2 = {_SENSITIVITY_COUNTS_PER_MS2}",
            "",
        ]
    return lines


def _array_of_tables(name: str, entries: list[dict]) -> list[str]:
    """``[[name]]`` tables, one per entry, its items in order."""
    lines = []
    for entry in entries:
        lines += [f"[[{name}]]"] + [f"{k} = {_toml_value(v)}" for k, v in entry.items()] + [""]
    return lines


def _train_toml(name: str) -> list[str]:
    """The ``[trains.<name>]`` table of :data:`TRAIN_TABLES`."""
    table = TRAIN_TABLES[name]
    return [
        f"[trains.{name}]",
        f"weights_known = {_toml_value(table['weights_known'])}",
        "vehicles = [",
        *(f"  {_toml_value(v)}," for v in table["vehicles"]),
        "]",
        "",
    ]
