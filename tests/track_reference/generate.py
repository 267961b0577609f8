"""Write the track reference set: passages of a continuous track over a deck on bearings, made by
the independent FE code :mod:`.fe`, read by two optoNCDT 1420 lasers with white + 1/f noise,
written in the field formats by the writers below (nothing from the product is imported).

    python -m tests.track_reference.generate                 # every case
    python -m tests.track_reference.generate --case drift    # some
    python -m tests.track_reference.generate --guard         # only data/guard.json

Each case goes to ``tests/track_reference/data/<case>/``: ``campaign/`` (``campaign.toml``,
``laser/P1.csv``, and ``accel/`` for the bearing cases), ``truth.json`` and, for a few cases,
``w_true.npy`` (noise-free midspan deflection at the record's samples, float32, m).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from tests.track_reference import fe

DATA = Path(__file__).resolve().parent / "data"
FS_HZ = 1000.0
DT_S = 1e-4
T_ENTRY_S = 1.5
"""Train front at x = 0, seconds after the record's first sample."""
TAIL_S = 2.0
"""Recorded after the last axle leaves the span (s)."""
START_NS = 1_620_810_000_000_000_000  # 2021-05-12T09:00:00Z, the record's first sample
AMBIENT_START_NS = 1_620_808_200_000_000_000  # 2021-05-12T08:30:00Z
X_LASER_M = 9.925
LASERS = (
    {
        "id": "L3",
        "channel": 1,
        "x_m": X_LASER_M,
        "y_m": -1.2,
        "range_mm": 50,
        "sign": 1,
        "d_ref_mm": 24.3172,
    },
    {
        "id": "L6",
        "channel": 2,
        "x_m": X_LASER_M,
        "y_m": 1.2,
        "range_mm": 50,
        "sign": 1,
        "d_ref_mm": 26.0815,
    },
)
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
STRUCTURE = fe.Structure()
"""Deck, two UIC60 rails, ballast and embankment layers (fe.Structure's defaults)."""
ACCEL_FS_HZ = 100.0
ACCEL_S = 600.0
ACCEL_COUNTS_PER_MS2 = 2.5e4
ACCEL_NOISE_MS2 = 2.0e-5
CHAIN2_DELAY_S = 2.0e-3
AMBIENT_RMS_MS2 = (3.0e-4, 1.2e-4, 6.0e-5)
"""Peak-sensor rms of the modal accelerations of modes 1, 2, 3 in the ambient records."""
AMBIENT_ZETA_FLOOR = 0.01


def axles() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Every axle's distance behind the train's front (m) and load (N), from the vehicles."""
    off, P, x0 = [], [], 0.0
    for v in TRAIN_VEHICLES:
        for _ in range(v.get("repeat", 1)):
            off += [x0 + a for a in v["axle_offsets_m"]]
            P += [1e3 * p for p in v["axle_loads_kN"]]
            x0 += v["length_m"]
    return tuple(off), tuple(P)


@dataclass(frozen=True)
class Noise:
    """Per laser, independent: white (rms) plus a 1/f wander (rms over the record), shaped by
    FFT: amplitude ~ f^-1/2 from f_lo to Nyquist, flat below f_lo, no DC."""

    white_m: float = 2.0e-6
    pink_m: float = 1.0e-6
    f_lo_Hz: float = 0.05


NOISES = {
    "white": Noise(pink_m=0.0),
    "pink": Noise(),
    "pink_strong": Noise(pink_m=3.0e-6, f_lo_Hz=0.02),
}


@dataclass(frozen=True)
class Physics:
    """One FE run (hashable)."""

    zeta1: float = 0.0  # deck modal damping of mode 1
    bearing_k_N_m: float = math.inf
    speed_factor: float = 1.0
    mass_fraction: float = 0.0
    sprung_fraction: float = 0.0
    body_freq_Hz: float = 1.5
    body_zeta: float = 0.15
    n_deck: int = 80
    dt_s: float = DT_S

    def structure(self) -> fe.Structure:
        # non-Rayleigh modal damping: mode 1 zeta1, mode 2 1.25 zeta1, every higher 1.5 zeta1
        z = self.zeta1
        return replace(
            STRUCTURE,
            bearing_k_N_m=self.bearing_k_N_m,
            zeta_modes=(z, 1.25 * z) if z else (),
            zeta_rest=1.5 * z,
            n_deck=self.n_deck,
        )

    def speed_m_s(self) -> float:
        return MANIFEST_SPEED_KMH / 3.6 * self.speed_factor

    def train(self) -> fe.Train:
        off, P = axles()
        return fe.Train(
            off,
            P,
            self.speed_m_s(),
            T_ENTRY_S,
            mass_fraction=self.mass_fraction,
            sprung_fraction=self.sprung_fraction,
            body_freq_Hz=self.body_freq_Hz,
            body_zeta=self.body_zeta,
        )

    def samples(self) -> int:
        """Samples of the record: to TAIL_S after the last axle leaves the span."""
        off, _ = axles()
        t_leave = T_ENTRY_S + (max(off) + STRUCTURE.span_m) / self.speed_m_s()
        return math.ceil((t_leave + TAIL_S) * FS_HZ)


@dataclass(frozen=True)
class Case:
    name: str
    physics: Physics = field(default_factory=Physics)
    hidden: tuple[str, ...] = ("axle_loads",)
    noise: str = "pink"
    seed: int = 0
    drift_offset_m: float = 0.0
    drift_m_s: float = 0.0
    ambient: bool = False
    save_w: bool = False


def _cases() -> dict[str, Case]:
    A = ("axle_loads",)
    c = [
        Case("none_s00", noise="pink", seed=100, save_w=True),
        Case("none_s01", noise="pink", seed=101),
        Case("none_s02", noise="white", seed=102),
        Case("none_s03", noise="pink_strong", seed=103),
        Case("damping_2", Physics(zeta1=0.02), (*A, "bridge_damping"), seed=1, save_w=True),
        Case("damping_6", Physics(zeta1=0.06), (*A, "bridge_damping"), seed=2),
        Case(
            "bearings_2e9",
            Physics(bearing_k_N_m=2e9),
            (*A, "elastic_bearings"),
            seed=3,
            ambient=True,
        ),
        Case(
            "bearings_5e9",
            Physics(bearing_k_N_m=5e9),
            (*A, "elastic_bearings"),
            seed=4,
            ambient=True,
        ),
        Case(
            "bearings_1e10",
            Physics(bearing_k_N_m=1e10),
            (*A, "elastic_bearings"),
            seed=5,
            ambient=True,
        ),
        Case(
            "bearings_2e9_d3",
            Physics(zeta1=0.03, bearing_k_N_m=2e9),
            (*A, "elastic_bearings", "bridge_damping"),
            seed=6,
        ),
        Case(
            "bearings_5e9_d3",
            Physics(zeta1=0.03, bearing_k_N_m=5e9),
            (*A, "elastic_bearings", "bridge_damping"),
            seed=7,
        ),
        Case("speed_high_4", Physics(speed_factor=1.04), (*A, "speed_error"), seed=8),
        Case("speed_low_3", Physics(speed_factor=0.97), (*A, "speed_error"), seed=9),
        Case(
            "drift",
            Physics(),
            (*A, "sensor_drift"),
            seed=10,
            drift_offset_m=30e-6,
            drift_m_s=12e-6,
        ),
        Case("train_mass", Physics(mass_fraction=1.0), (*A, "train_mass"), seed=11),
        Case("sprung", Physics(sprung_fraction=0.85), (*A, "vehicle_suspension"), seed=12),
        Case(
            "damping_speed",
            Physics(zeta1=0.02, speed_factor=1.03),
            (*A, "bridge_damping", "speed_error"),
            seed=13,
        ),
        Case(
            "damping_bearings",
            Physics(zeta1=0.04, bearing_k_N_m=1e10),
            (*A, "bridge_damping", "elastic_bearings"),
            seed=14,
            ambient=True,
        ),
        Case(
            "three",
            Physics(zeta1=0.04, bearing_k_N_m=1e10, speed_factor=1.02),
            (*A, "bridge_damping", "elastic_bearings", "speed_error"),
            seed=15,
            ambient=True,
        ),
    ]
    return {x.name: x for x in c}


CASES = _cases()

#: Short coarse runs guarded by test_track_data.py (data/guard.json).
GUARD_PHYSICS = {
    "damping_bearings": Physics(zeta1=0.04, bearing_k_N_m=1e10, n_deck=8, dt_s=5e-4),
    "sprung": Physics(sprung_fraction=0.85, n_deck=8, dt_s=5e-4),
    "train_mass": Physics(mass_fraction=1.0, n_deck=8, dt_s=5e-4),
}
GUARD_SAMPLES = 2500


def noise_free(physics: Physics, n_samples: int | None = None) -> np.ndarray:
    """The FE's midspan deflection (m, up) at the record's samples."""
    n = n_samples or physics.samples()
    t = np.arange(n) / FS_HZ
    return fe.simulate(physics.structure(), physics.train(), t, physics.dt_s)


# ---------------------------------------------------------------------------------------------
# the lasers


def pink(n: int, fs: float, f_lo: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-rms noise with a 1/f power spectrum above f_lo (flat below, no DC), FFT-shaped on
    twice the length (so the record is not periodic)."""
    m = 2 * n
    spec = np.fft.rfft(rng.standard_normal(m))
    f = np.fft.rfftfreq(m, 1 / fs)
    shape = 1 / np.sqrt(np.maximum(f, f_lo))
    shape[0] = 0.0
    x = np.fft.irfft(spec * shape, m)[:n]
    return x / np.std(x)


def mm_to_code(d_mm: np.ndarray, range_mm: float) -> np.ndarray:
    """FORMATS.md 3: d_mm = (x * 102 / 65520 - 1) * MR / 100, solved for x, nearest code."""
    return np.rint((np.asarray(d_mm) * 100.0 / range_mm + 1.0) * 65520.0 / 102.0).astype(np.int64)


def code_to_mm(x: np.ndarray, range_mm: float) -> np.ndarray:
    return (np.asarray(x, float) * 102.0 / 65520.0 - 1.0) * range_mm / 100.0


def laser_codes(case: Case, w: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Codes (n, 2) of the two lasers reading the deflection w (m, up): d = d_ref + sign w +
    drift + white + 1/f, quantized."""
    nz = NOISES[case.noise]
    n = len(w)
    t = np.arange(n) / FS_HZ
    drift = case.drift_offset_m + case.drift_m_s * (t - T_ENTRY_S)
    codes = []
    for las in LASERS:
        e = nz.white_m * rng.standard_normal(n)
        if nz.pink_m:
            e = e + nz.pink_m * pink(n, FS_HZ, nz.f_lo_Hz, rng)
        d_mm = las["d_ref_mm"] + 1e3 * (las["sign"] * w + drift + e)
        codes.append(mm_to_code(d_mm, las["range_mm"]))
    return np.stack(codes, axis=1)


def record_offset(codes: np.ndarray, w: np.ndarray, case: Case) -> float:
    """``base.offset_m`` in the record's sense: the bending record is the mean of the lasers'
    ``d - median(d over the quiet first second)``; what it carries besides w at the entry is
    the drift line's value there minus the quiet medians of (drift + noise + quantization)."""
    nq = int(FS_HZ)
    vals = []
    for i, las in enumerate(LASERS):
        d_m = 1e-3 * code_to_mm(codes[:, i], las["range_mm"])
        e = d_m - 1e-3 * las["d_ref_mm"] - las["sign"] * w
        vals.append(las["sign"] * (case.drift_offset_m - np.median(e[:nq])))
    return float(np.mean(vals))


# ---------------------------------------------------------------------------------------------
# writers (our own, per FORMATS.md)


def iso_ns(t_ns: int) -> str:
    s, ns = divmod(int(t_ns), 1_000_000_000)
    return datetime.fromtimestamp(s, UTC).strftime("%Y-%m-%dT%H:%M:%S") + f".{ns:09d}Z"


def write_csv(path: Path, codes: np.ndarray, t0_ns: int, rng: np.random.Generator) -> None:
    """sensorTOOL export: preamble with the measuring rate, ``;`` separator, decimal point,
    epoch in ms with one decimal and a PC-clock jitter of -0.2 ... +0.2 ms (uniform on the
    0.1 ms grid, so the reader's median recovers the exact t0, a whole ms)."""
    n = codes.shape[0]
    assert t0_ns % 1_000_000 == 0
    jitter = rng.integers(-2, 3, size=n)  # tenths of a ms
    tenth = 10 * (t0_ns // 1_000_000 + np.arange(n)) + jitter
    d = [code_to_mm(codes[:, i], LASERS[i]["range_mm"]) for i in range(codes.shape[1])]
    start = datetime.fromtimestamp(t0_ns / 1e9, UTC).isoformat(timespec="seconds")
    lines = [
        "optoNCDT ILD1420 measurement protocol",
        "sensorTOOL 1.8.0",
        "Sensor;ILD1420-50;ILD1420-50",
        "Measuring rate;1 kHz",
        f"Start;{start}",
        "",
        " Epoch time (ms) ; Distance1 (mm) ; Distance2 (mm) ",
    ]
    body = [f"{tenth[k] // 10}.{tenth[k] % 10};{d[0][k]:.5f};{d[1][k]:.5f}" for k in range(n)]
    path.write_text("\n".join(lines + body) + "\n", encoding="utf-8")


def write_mseed(path: Path, traces: list[tuple[str, int, float, np.ndarray]]) -> None:
    """miniSEED 2.4, Steim2, int32 counts, via obspy; clock-locked flag and timing quality."""
    from obspy import Stream, Trace, UTCDateTime

    st = Stream()
    for nslc, t0_ns, fs, counts in traces:
        net, sta, loc, cha = nslc.split(".")
        tr = Trace(
            np.asarray(counts, dtype=np.int32),
            header={
                "network": net,
                "station": sta,
                "location": loc,
                "channel": cha,
                "sampling_rate": fs,
                "starttime": UTCDateTime(ns=int(t0_ns)),
            },
        )
        tr.stats.mseed = {"blkt1001": {"timing_quality": 100}, "dataquality": "D"}
        st.append(tr)
    st.write(str(path), format="MSEED", encoding="STEIM2", reclen=512)
    data = bytearray(path.read_bytes())
    for pos in range(0, len(data), 512):
        data[pos + 37] |= 0x20  # I/O flags: clock locked
    path.write_bytes(bytes(data))


def accel_sensors() -> list[dict]:
    L = STRUCTURE.span_m
    out = []
    for c, y in ((1, -2.0), (2, 2.0)):
        for i in range(7):
            out.append(
                {
                    "id": f"A{c}{i + 1}",
                    "nslc": f"XX.BRC{c}.{i + 1:02d}.HNZ",
                    "x_m": round(i * L / 6, 4),
                    "y_m": y,
                    "chain": c,
                }
            )
    return out


def toml_str(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(toml_str(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_str(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, float) else str(v)


def write_manifest(path: Path, case: Case, n: int, ambient: bool) -> None:
    t_first = START_NS
    t_last = START_NS + round((n - 1) * 1e9 / FS_HZ)
    lines = [
        "[campaign]",
        f'id = "track-{case.name}"',
        'structure = "track-reference-span"',
        'timezone = "Europe/Rome"',
        "",
        "[bridge]",
        f"span_m = {STRUCTURE.span_m}",
        f"mass_per_length_kg_m = {STRUCTURE.deck_mass_kg_m}",
        "",
        "[bridge.track]  # two UIC60 rails",
        f"mass_per_length_kg_m = {STRUCTURE.rail_mass_kg_m}",
        f"EI_Nm2 = {STRUCTURE.rail_EI_Nm2:.6g}",
        "",
    ]
    if ambient:
        for a in accel_sensors():
            lines += [
                "[[accelerometers]]",
                f'id = "{a["id"]}"',
                f'nslc = "{a["nslc"]}"',
                f"x_m = {a['x_m']}",
                f"y_m = {a['y_m']}",
                'direction = "z"',
                f"sensitivity_counts_per_ms2 = {ACCEL_COUNTS_PER_MS2}",
                "",
            ]
    lines += laser_lines()
    lines += [
        "[[passages]]",
        'id = "P1"',
        'laser_files = ["laser/P1.csv"]',
        f'start = "{iso_ns(t_first)}"',
        f'end = "{iso_ns(t_last + round(1e9 / FS_HZ))}"',
        f"speed_kmh = {MANIFEST_SPEED_KMH}",
        'direction = "+x"',
        f'train = "{TRAIN_NAME}"',
        "",
        f"[trains.{TRAIN_NAME}]",
        "weights_known = true",
        "vehicles = [",
        *[f"  {toml_str(v)}," for v in TRAIN_VEHICLES],
        "]",
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# ---------------------------------------------------------------------------------------------
# ambient records


def ambient(case: Case, rng: np.random.Generator, folder: Path) -> dict:
    """10 minutes, two chains of seven vertical accelerometers, from the FE's own modes (deck
    and track, bearings included) below 45 Hz.  Each mode's acceleration is synthesised in the
    frequency domain as c_i H_i(f) W_i(f), H_i = w_i^2 / (w_i^2 - (2 pi f)^2 + 2 i zeta_i w_i
    2 pi f), W_i white: the response to an excitation whose force spectrum falls as f^-2, band
    limited at the 100 Hz rate (no aliasing, no flat share); plus white sensor noise, counts.
    Chain 2 is 2 ms late (a phase shift)."""
    s = case.physics.structure()
    asm, f_modes, phi = fe.modes(s, n_max=6, f_max_Hz=45.0)
    sensors = accel_sensors()
    Nx = asm.deck_shape_matrix(np.array([a["x_m"] for a in sensors[:7]]))
    shapes = Nx @ phi  # (7, modes)
    zetas = []
    n = int(ACCEL_S * ACCEL_FS_HZ)
    f = np.fft.rfftfreq(n, 1 / ACCEL_FS_HZ)
    om = 2 * np.pi * f
    modal = []
    for i, fi in enumerate(f_modes):
        zi = s.zeta_modes[i] if i < len(s.zeta_modes) else s.zeta_rest
        zi = max(zi, AMBIENT_ZETA_FLOOR)
        zetas.append(zi)
        wi = 2 * np.pi * fi
        H = wi**2 / (wi**2 - om**2 + 2j * zi * wi * om)
        W = np.fft.rfft(rng.standard_normal(n))
        modal.append(H * W)
    modal = np.array(modal)
    out = {}
    sh = shapes / np.max(np.abs(shapes), axis=0)
    for c in (1, 2):
        delay = (c - 1) * CHAIN2_DELAY_S
        rows = []
        for i, a in enumerate([x for x in sensors if x["chain"] == c]):
            spec = np.zeros(len(f), complex)
            for k in range(len(f_modes)):
                amp = AMBIENT_RMS_MS2[k] if k < len(AMBIENT_RMS_MS2) else 3e-5
                qk = np.fft.irfft(modal[k], n)
                spec += sh[i, k] * amp / np.std(qk) * modal[k]
            acc = np.fft.irfft(spec * np.exp(-1j * om * delay), n)
            acc = acc + ACCEL_NOISE_MS2 * rng.standard_normal(n)
            counts = np.rint(acc * ACCEL_COUNTS_PER_MS2).astype(np.int32)
            rows.append((a["nslc"], AMBIENT_START_NS + round(delay * 1e9), ACCEL_FS_HZ, counts))
        write_mseed(folder / f"BRC{c}.mseed", rows)
    # deck displacement at the supports relative to midspan, per mode
    xm = asm.deck_shape_matrix(np.array([0.0, STRUCTURE.span_m / 2, STRUCTURE.span_m])) @ phi
    out["modes"] = [
        {
            "f_Hz": float(f_modes[k]),
            "zeta": float(zetas[k]),
            "shape_at_sensors": [float(v) for v in sh[:, k]],
            "support_over_midspan": float(xm[0, k] / xm[1, k]) if abs(xm[1, k]) > 1e-12 else None,
            "rms_ms2_peak_sensor": AMBIENT_RMS_MS2[k] if k < len(AMBIENT_RMS_MS2) else 3e-5,
        }
        for k in range(len(f_modes))
    ]
    out.update(
        {
            "duration_s": ACCEL_S,
            "fs_hz": ACCEL_FS_HZ,
            "counts_per_ms2": ACCEL_COUNTS_PER_MS2,
            "sensor_noise_ms2": ACCEL_NOISE_MS2,
            "chain2_delay_s": CHAIN2_DELAY_S,
            "start_utc": iso_ns(AMBIENT_START_NS),
            "zeta_floor": AMBIENT_ZETA_FLOOR,
        }
    )
    return out


# ---------------------------------------------------------------------------------------------
# a case


def truth(case: Case, w: np.ndarray, offset_m: float, amb: dict | None) -> dict:
    p = case.physics
    s = p.structure()
    k = p.bearing_k_N_m
    hidden = set(case.hidden)
    t_front_ns = START_NS + round(T_ENTRY_S * 1e9)
    asm = fe.Assembly(s)
    zeta_info = {}
    if p.zeta1:
        zeta_info = {
            "deck_modes_Hz": [float(x) for x in asm.deck_modes_Hz[:5]],
            "deck_modes_zeta": [float(x) for x in asm.deck_modes_zeta[:5]],
        }
    return {
        "case": case.name,
        "campaign": f"track-{case.name}",
        "seed": case.seed,
        "hidden_effects": sorted(hidden),
        "params": {
            "base.EI_Nm2": s.deck_EI_Nm2,
            "base.t_entry_s": T_ENTRY_S,
            "base.offset_m": offset_m,
            "bridge_damping.zeta": p.zeta1,
            "speed_error.speed_factor": p.speed_factor,
            "sensor_drift.drift_m_s": case.drift_m_s,
            "elastic_bearings.compliance_m_N": 0.0 if math.isinf(k) else 1.0 / k,
            "train_mass.mass_fraction": p.mass_fraction,
            "vehicle_suspension.sprung_fraction": p.sprung_fraction,
            "vehicle_suspension.body_freq_Hz": p.body_freq_Hz,
            "vehicle_suspension.body_zeta": p.body_zeta,
            "load_scale.scale": 1.0,
        },
        "physics": {
            "deck_EI_Nm2": s.deck_EI_Nm2,
            "deck_mass_kg_m": s.deck_mass_kg_m,
            "span_m": s.span_m,
            "rail_mass_kg_m": s.rail_mass_kg_m,
            "rail_EI_Nm2": s.rail_EI_Nm2,
            "ballast_kf_Pa": s.kf_Pa,
            "ballast_cf_Pas": s.cf_Pas,
            "embankment_ke_Pa": s.ke_Pa,
            "embankment_ce_Pas": s.ce_Pas,
            "approach_m": s.approach_m,
            "bearing_k_N_m_per_support": None if math.isinf(k) else k,
            "deck_damping": (
                {
                    "kind": "modal (deck alone on its bearings)",
                    "zeta_mode1": p.zeta1,
                    "zeta_mode2": 1.25 * p.zeta1,
                    "zeta_higher": 1.5 * p.zeta1,
                    **zeta_info,
                }
                if p.zeta1
                else {"kind": "none (only the layers' c_f, c_e)"}
            ),
            "speed_kmh_true": MANIFEST_SPEED_KMH * p.speed_factor,
            "speed_kmh_manifest": MANIFEST_SPEED_KMH,
            "laser_drift": {"offset_m_at_entry": case.drift_offset_m, "drift_m_s": case.drift_m_s},
            "axles": "real (36 axles, moving forces on the rail)",
            "axle_mass": (
                {"mass_fraction": p.mass_fraction, "contact": "rail (convective terms, implicit)"}
                if p.mass_fraction
                else None
            ),
            "bodies": (
                {
                    "sprung_fraction": p.sprung_fraction,
                    "freq_Hz": p.body_freq_Hz,
                    "zeta": p.body_zeta,
                    "contact": "rail",
                    "unsprung": "massless (the full weight P acts at the contact)",
                }
                if p.sprung_fraction
                else None
            ),
        },
        "passage": {
            "id": "P1",
            "format": "sensorTOOL CSV",
            "samples": len(w),
            "fs_hz": FS_HZ,
            "t_first_sample_utc": iso_ns(START_NS),
            "t_front_at_x0_utc": iso_ns(t_front_ns),
            "t_front_at_x0_ns": t_front_ns,
            "peak_noise_free_mm": float(-w.min() * 1e3),
        },
        "noise": {
            **asdict(NOISES[case.noise]),
            "name": case.noise,
            "kind": "white + FFT-shaped 1/f, independent per laser",
            "quantization": "optoNCDT 1420 codes, 50 mm range",
        },
        "lasers": [dict(x) for x in LASERS],
        "fe": {
            "n_deck_elements": p.n_deck,
            "dt_s": p.dt_s,
            "scheme": "Newmark average acceleration",
            "code": "tests/track_reference/fe.py",
        },
        "ambient": amb,
        "notes": {
            "base.offset_m": "record sense: the bending record is the mean of the two lasers' "
            "d - median(d over the quiet first second); this is what it carries at the entry "
            "besides the deflection",
            "base.t_entry_s": "the front at x = 0, seconds after the record's first sample "
            "(computed by the generator, not by a reader)",
            "bridge_damping.zeta": "the deck's first-mode ratio; the damping is modal, mode 2 "
            "has 1.25x and higher modes 1.5x that ratio (not Rayleigh)",
        },
    }


def generate_case(case: Case, cache: dict | None = None) -> dict:
    t0 = time.time()
    cache = cache if cache is not None else {}
    if case.physics not in cache:
        cache[case.physics] = noise_free(case.physics)
    w = cache[case.physics]
    t_fe = time.time() - t0
    rng = np.random.default_rng(case.seed)
    codes = laser_codes(case, w, rng)
    folder = DATA / case.name
    camp = folder / "campaign"
    (camp / "laser").mkdir(parents=True, exist_ok=True)
    write_csv(camp / "laser" / "P1.csv", codes, START_NS, rng)
    amb = None
    if case.ambient:
        (camp / "accel").mkdir(exist_ok=True)
        amb = ambient(case, np.random.default_rng(10_000 + case.seed), camp / "accel")
    write_manifest(camp / "campaign.toml", case, len(w), case.ambient)
    tr = truth(case, w, record_offset(codes, w, case), amb)
    tr["timing_s"] = {"fe": round(t_fe, 1), "total": round(time.time() - t0, 1)}
    (folder / "truth.json").write_text(json.dumps(tr, indent=1) + "\n")
    if case.save_w:
        np.save(folder / "w_true.npy", w.astype(np.float32))
    elif (folder / "w_true.npy").exists():
        (folder / "w_true.npy").unlink()
    return tr


def write_guard() -> None:
    guard = {
        name: [float(x) for x in noise_free(p, GUARD_SAMPLES)[::10]]
        for name, p in GUARD_PHYSICS.items()
    }
    (DATA / "guard.json").write_text(json.dumps(guard) + "\n")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--case", action="append", choices=sorted(CASES))
    ap.add_argument("--guard", action="store_true", help="only data/guard.json")
    args = ap.parse_args(argv)
    DATA.mkdir(exist_ok=True)
    t0 = time.time()
    if not args.guard:
        cache: dict = {}
        for name in args.case or sorted(CASES):
            tr = generate_case(CASES[name], cache)
            print(
                f"{name}: {tr['passage']['samples']} samples, peak "
                f"{tr['passage']['peak_noise_free_mm'] * 1e3:.1f} um, "
                f"{tr['timing_s']['total']} s",
                flush=True,
            )
    write_guard()
    print(f"done in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()


def laser_lines() -> list[str]:
    """The manifest's ``[[lasers]]`` entries (TOML lines) of :data:`LASERS`."""
    lines = []
    for las in LASERS:
        lines += [
            "[[lasers]]",
            f'id = "{las["id"]}"',
            f"channel = {las['channel']}",
            f"x_m = {las['x_m']}",
            f"y_m = {las['y_m']}",
            f"range_mm = {las['range_mm']}",
            f"sign = {las['sign']}",
            "",
        ]
    return lines
