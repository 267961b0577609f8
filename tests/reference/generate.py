"""Write the reference data set: passages made by the independent FE code (:mod:`.fe`), read by
two optoNCDT 1420 lasers with a noise our likelihood does not assume, in the field formats.

Run by hand (a few minutes on one core)::

    python -m tests.reference.generate            # every case
    python -m tests.reference.generate --case drift --case gap

Each case goes to ``tests/reference/data/<case>/``: ``campaign/`` (the campaign folder:
``campaign.toml``, ``laser/``, and ``accel/`` for the elastic-bearing cases), ``truth.json``
and ``w_true.npy`` (the noise-free midspan deflection on the record's samples, float32, m; for
the ``none`` seeds only in ``none_s00``).  ``data/guard.json`` holds short coarse runs that
``test_reference_data.py`` recomputes, so a change of the generator shows.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import scipy.signal

from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.optoncdt import code_to_mm
from pipeline.signal.passage import campaign_record
from pipeline.synth.formats import (
    iso_utc,
    laser_codes,
    write_cbox,
    write_miniseed,
    write_sensortool,
)
from tests.reference import fe

DATA = Path(__file__).resolve().parent / "data"
FS_HZ = 1000.0
T_ENTRY_S = 3.0273
"""Train front at x = 0, seconds after the record's first sample."""
TAIL_S = 3.0
"""Free vibration recorded after the last force leaves the span (s)."""
X_LASER_M = 9.925
LASERS = (
    {"id": "L3", "channel": 1, "x_m": X_LASER_M, "y_m": -1.2, "range_mm": 50, "sign": 1},
    {"id": "L6", "channel": 2, "x_m": X_LASER_M, "y_m": 1.2, "range_mm": 50, "sign": 1},
)
D_REF_MM = 25.0
"""The lasers' reading at rest (mm from the start of the range)."""
MANIFEST_SPEED_KMH = 110.0
TRAIN_NAME = "regional-2L7C"
TRAIN_VEHICLES = (
    {
        "name": "loco",
        "length_m": 22.0,
        "axle_offsets_m": [2.5, 5.0, 17.0, 19.5],
        "axle_loads_kN": [200.0, 200.0, 200.0, 200.0],
        "repeat": 2,
    },
    {
        "name": "car",
        "length_m": 22.0,
        "axle_offsets_m": [2.5, 5.0, 17.0, 19.5],
        "axle_loads_kN": [125.0, 125.0, 125.0, 125.0],
        "repeat": 7,
    },
)
START_NS = 1_620_810_000_000_000_000  # 2021-05-12T09:00:00Z
GAP = fe.GapSpring(x_m=X_LASER_M, gap_m=0.7e-3, k_N_m=8.0e8)


@dataclass(frozen=True)
class Noise:
    """The lasers' noise: white plus an Ornstein-Uhlenbeck wander, independent per laser.

    Parameters
    ----------
    white_m : float
        Standard deviation of the white part per laser (m).
    wander_m : float
        Stationary standard deviation of the wander (m).
    wander_tau_s : float
        Its correlation time (s).
    """

    white_m: float = 2.0e-6
    wander_m: float = 1.0e-6
    wander_tau_s: float = 1.0


@dataclass(frozen=True)
class Physics:
    """What one FE run needs (hashable: cases with the same physics share one run)."""

    zeta: float = 0.0
    bearing_k_N_m: float = math.inf
    axles: bool = False
    speed_factor: float = 1.0
    mass_fraction: float = 0.0
    sprung_fraction: float = 0.0
    body_freq_Hz: float = 1.5
    body_zeta: float = 0.15
    gap: bool = False
    contact: str = "rail"
    n_elements: int = 80
    dt_s: float = 1e-4

    def structure(self) -> fe.Structure:
        """The FE structure (the sample campaign's bridge, track and layer)."""
        return fe.Structure(
            zeta=self.zeta,
            bearing_k_N_m=self.bearing_k_N_m,
            n_elements=self.n_elements,
            gap=GAP if self.gap else None,
            contact=self.contact,
        )

    def train(self) -> fe.Train:
        """The contacts: lumped by the junction rule, or the real axles."""
        rule = fe.axle_forces if self.axles else fe.lumped_forces
        offsets, loads = rule(list(TRAIN_VEHICLES))
        return fe.Train(
            offsets,
            loads,
            MANIFEST_SPEED_KMH / 3.6 * self.speed_factor,
            mass_fraction=self.mass_fraction,
            sprung_fraction=self.sprung_fraction,
            body_freq_Hz=self.body_freq_Hz,
            body_zeta=self.body_zeta,
        )


@dataclass(frozen=True)
class Case:
    """A reference passage: its physics, what is hidden, the measurement and the seed."""

    name: str
    physics: Physics
    hidden: tuple[str, ...]
    seed: int
    fmt: str = "cbox"
    offset_m: float = 0.0
    drift_m_s: float = 0.0
    ambient: bool = False
    noise: Noise = field(default_factory=Noise)


def _cases() -> dict[str, Case]:
    p = Physics
    cases = [Case(f"none_s{k:02d}", p(), (), k) for k in range(20)]
    cases += [
        Case("damping_2", p(zeta=0.02), ("bridge_damping",), 101),
        Case("damping_6", p(zeta=0.06), ("bridge_damping",), 102, fmt="csv"),
        Case("axle_loads", p(axles=True), ("axle_loads",), 103),
        Case("bearings_5e9", p(bearing_k_N_m=5e9), ("elastic_bearings",), 104, ambient=True),
        Case("speed_high_4", p(speed_factor=1.04), ("speed_error",), 105),
        Case("speed_low_3", p(speed_factor=0.97), ("speed_error",), 106, fmt="csv"),
        Case("drift", p(), ("sensor_drift",), 107, offset_m=30e-6, drift_m_s=12e-6),
        # the moving masses ride on the deck: on the rail the mesh does not resolve the rail's
        # dip under an 80 t point mass (README.md, "Moving masses")
        Case("train_mass", p(mass_fraction=1.0, contact="bridge"), ("train_mass",), 108),
        Case(
            "sprung",
            p(sprung_fraction=0.85, body_freq_Hz=1.5, body_zeta=0.15),
            ("vehicle_suspension",),
            109,
        ),
        Case("gap", p(gap=True), ("gap_support",), 110),
        Case(
            "three",
            p(axles=True, zeta=0.04, bearing_k_N_m=1e10),
            ("axle_loads", "bridge_damping", "elastic_bearings"),
            111,
            ambient=True,
        ),
        Case(
            "damping_speed", p(zeta=0.02, speed_factor=1.03), ("bridge_damping", "speed_error"), 112
        ),
    ]
    return {c.name: c for c in cases}


CASES = _cases()


def record_samples(physics: Physics) -> int:
    """Samples of a record: the quiet lead, the train's transit, the free vibration."""
    train = physics.train()
    clear = (19.85 + train.offsets_m.max()) / train.speed_m_s
    return round((T_ENTRY_S + clear + TAIL_S) * FS_HZ)


@lru_cache(maxsize=16)
def noise_free(physics: Physics, n: int | None = None) -> np.ndarray:
    """The FE midspan deflection (m, up) at the record's samples (``n`` of them)."""
    n = record_samples(physics) if n is None else n
    t_rel = np.arange(n) / FS_HZ - T_ENTRY_S
    run = fe.simulate(
        physics.structure(), physics.train(), t_rel, np.array([X_LASER_M]), dt_s=physics.dt_s
    )
    return run.w_m[0]


def laser_noise(n: int, noise: Noise, rng: np.random.Generator) -> np.ndarray:
    """``(2, n)`` noise of the two lasers (m): white plus an AR(1) sampled OU wander."""
    phi = math.exp(-1.0 / (FS_HZ * noise.wander_tau_s))
    innov = noise.wander_m * math.sqrt(1 - phi**2) * rng.standard_normal((2, n))
    innov[:, 0] = noise.wander_m * rng.standard_normal(2)  # stationary start
    wander = scipy.signal.lfilter([1.0], [1.0, -phi], innov, axis=1)
    return noise.white_m * rng.standard_normal((2, n)) + wander


def drift_line(case: Case, n: int) -> np.ndarray:
    """The laser drift (m, in the deflection's sense): ``offset + drift (t - t_entry)``."""
    if not (case.offset_m or case.drift_m_s):
        return np.zeros(n)
    return case.offset_m + case.drift_m_s * (np.arange(n) / FS_HZ - T_ENTRY_S)


def laser_readings_mm(case: Case, w_m: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """What each laser reads (mm from the start of its range), before quantization."""
    n = len(w_m)
    noise = laser_noise(n, case.noise, rng)
    base = w_m + drift_line(case, n)
    return [D_REF_MM + laser["sign"] * (base + noise[k]) * 1e3 for k, laser in enumerate(LASERS)]


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, float) else str(v)


def manifest_text(case: Case, laser_rel: str, window: tuple[int, int], sensors: list[dict]) -> str:
    """``campaign.toml`` of a case."""
    s = fe.Structure()
    lines = [
        "[campaign]",
        f'id = "reference-{case.name}"',
        'structure = "reference-fe-span"',
        'timezone = "Europe/Rome"',
        "",
        "[bridge]",
        f"span_m = {s.span_m}",
        f"mass_per_length_kg_m = {s.mass_kg_m}",
        "",
        "[bridge.track]",
        f"mass_per_length_kg_m = {s.rail_mass_kg_m}",
        f"EI_Nm2 = {s.rail_EI_Nm2}",
        "",
    ]
    for a in sensors:
        lines += (
            ["[[accelerometers]]"]
            + [
                f"{k} = {_toml(a[k])}"
                for k in ("id", "nslc", "x_m", "y_m", "direction", "sensitivity_counts_per_ms2")
            ]
            + [""]
        )
    for laser in LASERS:
        lines += ["[[lasers]]"] + [f"{k} = {_toml(v)}" for k, v in laser.items()] + [""]
    passage = {
        "id": "P1",
        "laser_files": [laser_rel],
        "start": iso_utc(window[0]),
        "end": iso_utc(window[1]),
        "speed_kmh": MANIFEST_SPEED_KMH,
        "direction": "+x",
        "train": TRAIN_NAME,
    }
    lines += ["[[passages]]"] + [f"{k} = {_toml(v)}" for k, v in passage.items()] + [""]
    lines += [f"[trains.{TRAIN_NAME}]", "weights_known = true", "vehicles = ["]
    lines += [f"  {_toml(v)}," for v in TRAIN_VEHICLES] + ["]", ""]
    return "\n".join(lines)


def write_laser(
    folder: Path, case: Case, d_mm: list[np.ndarray], t0_ns: int, rng: np.random.Generator
) -> tuple[str, list[np.ndarray]]:
    """Write the laser record; returns its path relative to the campaign folder and the codes
    written."""
    (folder / "laser").mkdir(parents=True, exist_ok=True)
    codes = [laser_codes(d) for d in d_mm]
    if case.fmt == "cbox":
        rel = "laser/P1.cbox.bin"
        write_cbox(
            folder / rel,
            np.stack(codes, axis=1),
            t0_ns=t0_ns,
            counter0=int(rng.integers(0, 2**32)),
            frames_per_packet=100,
        )
    else:
        rel = "laser/P1.csv"
        mm = [(c * 102 / 65520 - 1) * 50 / 100 for c in codes]
        write_sensortool(folder / rel, mm, t0_ns=t0_ns, jitter_ms=0.3, rng=rng)
    return rel, codes


def record_zero_error_m(codes: list[np.ndarray]) -> float:
    """What the passage baseline (the median of each laser's quiet first second) leaves in the
    bending record as a constant (m): ``mean_k sign_k (d_ref - median_k)``."""
    quiet = round(FS_HZ)
    out = [
        laser["sign"] * (D_REF_MM - np.median(code_to_mm(c[:quiet], laser["range_mm"]))) * 1e-3
        for c, laser in zip(codes, LASERS, strict=True)
    ]
    return float(np.mean(out))


# --- ambient record of the elastic-bearing cases ---------------------------------------------

AMBIENT_MINUTES = 10.0
AMBIENT_FS_HZ = 100.0
"""The pipeline's OMA decimates to 100 Hz or less anyway; 100 Hz keeps the files small."""
AMBIENT_F_MAX_HZ = 45.0
"""Modes below this are excited (the two lowest bending modes; an anti-alias filter is assumed)."""
AMBIENT_ZETA = 0.012
AMBIENT_RMS_MS2 = (3e-4, 1e-4)
"""RMS acceleration of each mode's coordinate (m/s^2), mode 1 first."""
ACCEL_NOISE_MS2 = 2e-5
SENSITIVITY = 2.0e5
CHAIN_OFFSET_S = 0.0015
AMBIENT_START_NS = START_NS - 3_600_000_000_000


def sensors() -> list[dict]:
    """Two chains of seven vertical accelerometers at y = -2 and +2 m (the sample's layout)."""
    out = []
    for c, y in ((1, -2.0), (2, 2.0)):
        for k in range(7):
            out.append(
                {
                    "id": f"A{c}{k + 1}",
                    "nslc": f"XX.BRC{c}.{k + 1:02d}.HNZ",
                    "x_m": round(19.85 * k / 6, 4),
                    "y_m": y,
                    "direction": "z",
                    "sensitivity_counts_per_ms2": SENSITIVITY,
                    "chain": c - 1,
                }
            )
    return out


def fe_modes(physics: Physics, f_max_Hz: float = AMBIENT_F_MAX_HZ) -> tuple[np.ndarray, np.ndarray]:
    """The FE model's own modes below ``f_max_Hz``: frequencies (Hz) and bridge shapes at the
    sensors ``(n_modes, n_sensors)`` (the largest absolute value +1)."""
    mat = fe.assemble(physics.structure())
    f, phi = fe.natural_modes(mat, 6)
    keep = f < f_max_Hz
    x = np.array([s["x_m"] for s in sensors()])
    shapes = (fe.bridge_output(mat.mesh, x) @ phi[:, keep]).T
    peak = shapes[np.arange(len(shapes)), np.abs(shapes).argmax(axis=1)]
    return f[keep], shapes / peak[:, None]


def modal_response(
    f_hz: np.ndarray, zeta: float, fs_fine: float, n: int, rng: np.random.Generator
) -> np.ndarray:
    """``(n_modes, n)`` modal accelerations (m/s^2, RMS ``AMBIENT_RMS_MS2``): each mode an
    oscillator driven by white noise, discretized exactly for a held force; the output is
    ``-2 zeta w q' - w^2 q``, the acceleration less the force's direct share."""
    out = np.empty((len(f_hz), n))
    for i, f in enumerate(f_hz):
        w = 2 * math.pi * f
        a = np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]])
        # the mode's acceleration without the force's direct share (a white force held per
        # fine step would put two thirds of the variance into aliased white noise)
        c = np.array([[-(w**2), -2 * zeta * w]])
        sys_d = scipy.signal.cont2discrete(
            (a, np.array([[0.0], [1.0]]), c, [[0.0]]), 1 / fs_fine, method="zoh"
        )
        b_num, a_den = scipy.signal.ss2tf(*sys_d[:4])
        acc = scipy.signal.lfilter(b_num[0], a_den, rng.standard_normal(n))
        out[i] = acc * AMBIENT_RMS_MS2[i] / acc.std()
    return out


def write_ambient(folder: Path, physics: Physics, rng: np.random.Generator) -> dict:
    """Ten minutes of two chains over the FE modes (miniSEED, one file per chain)."""
    (folder / "accel").mkdir(parents=True, exist_ok=True)
    f, shapes = fe_modes(physics)
    oversample = 20
    fs_fine = AMBIENT_FS_HZ * oversample
    shift = round(CHAIN_OFFSET_S * fs_fine)
    assert abs(shift - CHAIN_OFFSET_S * fs_fine) < 1e-9, "chain offset off the fine grid"
    n = round(AMBIENT_MINUTES * 60 * AMBIENT_FS_HZ)
    q = modal_response(f, AMBIENT_ZETA, fs_fine, n * oversample + shift + 1, rng)
    sens = sensors()
    chain = np.array([s["chain"] for s in sens])
    for c in (0, 1):
        rows = np.flatnonzero(chain == c)
        idx = np.arange(n) * oversample + (shift if c else 0)
        acc = shapes[:, rows].T @ q[:, idx] + ACCEL_NOISE_MS2 * rng.standard_normal((7, n))
        counts = np.rint(acc * SENSITIVITY).astype(np.int32)
        t0 = AMBIENT_START_NS + (round(CHAIN_OFFSET_S * 1e9) if c else 0)
        traces = [(sens[r]["nslc"], t0, AMBIENT_FS_HZ, counts[j]) for j, r in enumerate(rows)]
        write_miniseed(folder / "accel" / f"BRC{c + 1}.mseed", traces)
    return {
        "minutes": AMBIENT_MINUTES,
        "fs_hz": AMBIENT_FS_HZ,
        "zeta": AMBIENT_ZETA,
        "rms_ms2_per_mode": list(AMBIENT_RMS_MS2),
        "sensor_noise_ms2": ACCEL_NOISE_MS2,
        "chain_offset_s": CHAIN_OFFSET_S,
        "modes": [
            {
                "kind": "bending",
                "order": k + 1,
                "f_Hz": float(f[k]),
                "zeta": AMBIENT_ZETA,
                "shape": {s["id"]: float(shapes[k, i]) for i, s in enumerate(sens)},
            }
            for k in range(len(f))
        ],
    }


# --- truth -------------------------------------------------------------------------------------


def true_params(case: Case, t_entry_s: float, zero_error_m: float) -> dict[str, float]:
    """Every parameter of our model's library at its true value (neutral where absent).

    ``base.offset_m`` is the record's zero minus the bridge at rest as the passage baseline
    leaves it: the laser offset at the train's entry plus ``zero_error_m`` (the baseline's own
    error: minus the quiet second's median of the drift line and of the noise)."""
    p = case.physics
    s = p.structure()
    k = p.bearing_k_N_m
    return {
        "base.EI_Nm2": s.EI_Nm2,
        "base.t_entry_s": t_entry_s,
        "base.offset_m": case.offset_m + zero_error_m,
        "bridge_damping.zeta": p.zeta,
        "speed_error.speed_factor": p.speed_factor,
        "sensor_drift.drift_m_s": case.drift_m_s,
        "elastic_bearings.compliance_m_N": 0.0 if math.isinf(k) else 1.0 / k,
        "train_mass.mass_fraction": p.mass_fraction,
        "vehicle_suspension.sprung_fraction": p.sprung_fraction,
        "vehicle_suspension.body_freq_Hz": p.body_freq_Hz,
        "vehicle_suspension.body_zeta": p.body_zeta,
        "load_scale.scale": 1.0,
        "ballast_coupling.kf_Pa": s.kf_Pa,
        "ballast_coupling.cf_Pas": s.cf_Pas,
    }


def truth(
    case: Case, w: np.ndarray, t_entry_s: float, zero_error_m: float, t_front_ns: int, extra: dict
) -> dict:
    """The truth file's content."""
    s = case.physics.structure()
    n = len(w)
    out = {
        "case": case.name,
        "campaign": f"reference-{case.name}",
        "seed": case.seed,
        "hidden_effects": list(case.hidden),
        "params": true_params(case, t_entry_s, zero_error_m),
        "passage": {
            "id": "P1",
            "format": case.fmt,
            "samples": n,
            "speed_kmh_manifest": MANIFEST_SPEED_KMH,
            "speed_kmh_true": MANIFEST_SPEED_KMH * case.physics.speed_factor,
            "t_front_at_x0_utc": iso_utc(t_front_ns),
            "peak_noise_free_mm": float(-w.min() * 1e3),
            "loads": "real axles" if case.physics.axles else "lumped (junction rule)",
        },
        "noise": {
            **asdict(case.noise),
            "quantization": "optoNCDT 1420 codes, 50 mm range",
            "lasers_independent": True,
            "twist": 0.0,
        },
        "structure": {k: v for k, v in asdict(s).items() if k != "gap"},
        "fe": {
            "n_elements": case.physics.n_elements,
            "dt_s": case.physics.dt_s,
            "scheme": "Newmark average acceleration",
            "code": "tests/reference/fe.py",
        },
        "notes": {
            "base.offset_m": (
                "in the record's sense: the lasers' offset at the train's entry "
                f"({case.offset_m:g} m) plus what the passage baseline (median of the quiet "
                "first second, per laser) leaves: minus that second's median of the drift line "
                "and of the noise (the wander's share), from the codes written"
            ),
            "vehicle_suspension": "the unsprung remainder is massless (as our model's "
            "vehicle_suspension without train_mass)",
        },
        **extra,
    }
    if case.physics.gap:
        out["gap_support"] = asdict(GAP)
    return out


def write_case(case: Case, root: Path = DATA) -> dict:
    """Write one case's folder; returns its truth."""
    out = root / case.name
    camp = out / "campaign"
    if camp.exists():
        for p in sorted(camp.rglob("*"), reverse=True):
            p.unlink() if p.is_file() else p.rmdir()
    camp.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(case.seed)
    w = noise_free(case.physics)
    n = len(w)
    t0_ns = START_NS
    d_mm = laser_readings_mm(case, w, rng)
    rel, codes = write_laser(camp, case, d_mm, t0_ns, rng)
    extra = {}
    sens = []
    if case.ambient:
        extra["ambient"] = write_ambient(camp, case.physics, rng)
        sens = sensors()
    window = (t0_ns - 500_000, t0_ns + n * 1_000_000 - 500_000)
    (camp / "campaign.toml").write_text(manifest_text(case, rel, window, sens))
    t_front_ns = t0_ns + round(T_ENTRY_S * 1e9)
    rec = campaign_record(read_campaign(camp), "P1")
    t_entry = (t_front_ns - rec.t0_ns) / 1e9
    doc = truth(case, w, t_entry, record_zero_error_m(codes), t_front_ns, extra)
    (out / "truth.json").write_text(json.dumps(doc, indent=1) + "\n")
    if not case.name.startswith("none_") or case.name == "none_s00":
        np.save(out / "w_true.npy", w.astype(np.float32))
    return doc


# --- the guard: short coarse runs the test recomputes ------------------------------------------

GUARD_PHYSICS = {
    "three": replace(CASES["three"].physics, n_elements=20, dt_s=1e-3),
    "sprung": replace(CASES["sprung"].physics, n_elements=20, dt_s=1e-3),
    "gap": replace(CASES["gap"].physics, n_elements=20, dt_s=1e-3),
}
GUARD_SAMPLES = 4000


def guard_runs() -> dict[str, list[float]]:
    """Coarse noise-free records of a few cases (4 s from the record's start, every 10 ms)."""
    return {k: noise_free(p, GUARD_SAMPLES)[::10].tolist() for k, p in GUARD_PHYSICS.items()}


def main(argv: list[str] | None = None) -> int:
    """Write the cases named (all by default) and the guard."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", choices=sorted(CASES), help="case to write")
    ap.add_argument("--out", type=Path, default=DATA)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.case or list(CASES):
        doc = write_case(CASES[name], args.out)
        print(
            f"{name}: peak {doc['passage']['peak_noise_free_mm']:.4f} mm, "
            f"t_entry {doc['params']['base.t_entry_s']:.6f} s",
            flush=True,
        )
    if not args.case:
        (args.out / "guard.json").write_text(json.dumps(guard_runs()) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
