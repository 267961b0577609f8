"""The numbers of README.md: the damping really present (free-decay fits), the convergence of the
FE reference, and its distance from our model.  Run by hand (several minutes)::

    python -m tests.reference.measure [--only damping|convergence|model] > measured.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace

import numpy as np
import scipy.optimize

from pipeline.physics.assembly import Beam
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import Train
from tests.reference import fe
from tests.reference.generate import (
    CASES,
    FS_HZ,
    MANIFEST_SPEED_KMH,
    T_ENTRY_S,
    TRAIN_NAME,
    TRAIN_VEHICLES,
    X_LASER_M,
    Physics,
    noise_free,
)


def exit_time_s(physics: Physics) -> float:
    """Record time (s) when the last force has left the rail's far end."""
    s, train = physics.structure(), physics.train()
    return T_ENTRY_S + (s.span_m + s.approach_m + train.offsets_m.max()) / train.speed_m_s


def free_decay_fit(w: np.ndarray, t0_s: float, f_guess_Hz: float) -> dict:
    """Fit ``sum_k exp(-s_k t) (a_k cos w_k t + b_k sin w_k t)`` (modes 1 and 3) to the free
    vibration after ``t0_s``; returns f (Hz) and zeta of mode 1."""
    t = np.arange(len(w)) / FS_HZ
    keep = t >= t0_s
    tt, y = t[keep] - t0_s, w[keep]

    def model(p):
        out = np.zeros_like(tt)
        for k in range(2):
            s, om, a, b = p[4 * k : 4 * k + 4]
            out += np.exp(-s * tt) * (a * np.cos(om * tt) + b * np.sin(om * tt))
        return out

    amp = np.abs(y).max()
    w1 = 2 * math.pi * f_guess_Hz
    p0 = [0.02 * w1, w1, amp, 0.0, 0.02 * 9 * w1, 9 * w1, amp / 100, 0.0]
    best = None
    for z0 in (0.0, 0.02, 0.06):
        p0[0], p0[4] = z0 * w1 + 1e-3, z0 * 9 * w1 + 1e-3
        res = scipy.optimize.least_squares(lambda p: model(p) - y, p0, x_scale="jac")
        if best is None or res.cost < best.cost:
            best = res
    s, om = best.x[0], best.x[1]
    return {
        "f_Hz": om / (2 * math.pi),
        "zeta": s / math.hypot(s, om),
        "fit_rms_m": float(np.sqrt(np.mean(best.fun**2))),
        "amplitude_m": float(amp),
        "window_s": [t0_s, float(t[-1])],
    }


def damping() -> dict:
    """Free-decay fits of the damped cases, beside the complex eigenvalues of the FE system."""
    out = {}
    for name in ("damping_2", "damping_6", "three", "damping_speed", "none_s00"):
        p = CASES[name].physics
        w = noise_free(p)
        mat = fe.assemble(p.structure())
        f, _ = fe.natural_modes(mat, 1)
        fit = free_decay_fit(w, exit_time_s(p) + 0.05, f[0])
        out[name] = {
            "zeta_nominal": p.zeta,
            "free_decay": fit,
            "complex_mode_zeta": fe.complex_damping(mat, 3).tolist(),
            "rayleigh_a_b": list(mat.rayleigh),
        }
    return out


def _diff(a: np.ndarray, b: np.ndarray) -> dict:
    d = (a - b) * 1e6
    return {
        "max_um": float(np.abs(d).max()),
        "rms_um": float(np.sqrt(np.mean(d**2))),
        "t_of_max_s": float(np.argmax(np.abs(d)) / FS_HZ),
    }


CONVERGENCE_CASES = ("none_s00", "damping_2", "bearings_5e9", "train_mass", "sprung")


def convergence(names: tuple[str, ...] = CONVERGENCE_CASES) -> dict:
    """Elements and step halved: the change of the midspan record (um)."""
    out = {}
    for name in names:
        p = CASES[name].physics
        base = noise_free(p)
        n = len(base)
        fine_x = noise_free(replace(p, n_elements=2 * p.n_elements), n)
        fine_t = noise_free(replace(p, dt_s=p.dt_s / 2), n)
        coarse_t = noise_free(replace(p, dt_s=2 * p.dt_s), n)
        out[name] = {
            "peak_um": float(-base.min() * 1e6),
            f"elements_{p.n_elements}_vs_{2 * p.n_elements}": _diff(base, fine_x),
            f"dt_{p.dt_s:g}_vs_{p.dt_s / 2:g}": _diff(base, fine_t),
            f"dt_{2 * p.dt_s:g}_vs_{p.dt_s / 2:g}": _diff(coarse_t, fine_t),
        }
    return out


def our_model(effects: list, dx_m: float | None) -> Model:
    """Our model of the reference bridge and train at the manifest's speed."""
    train = Train.from_manifest(
        TRAIN_NAME, {"weights_known": True, "vehicles": [dict(v) for v in TRAIN_VEHICLES]}
    )
    s = fe.Structure()
    case = BridgeCase(
        s.span_m,
        s.mass_kg_m,
        s.EI_Nm2,
        train,
        MANIFEST_SPEED_KMH / 3.6,
        (X_LASER_M,),
        Beam(s.rail_mass_kg_m, s.rail_EI_Nm2),
    )
    return Model(case, effects, dx_m=dx_m)


def model_effects(name: str) -> list:
    """Our library's effects at the true values of a case."""
    p = CASES[name].physics
    eff: list = []
    if p.zeta:
        eff.append(("bridge_damping", {"zeta": p.zeta}))
    if p.axles:
        eff.append("axle_loads")
    if math.isfinite(p.bearing_k_N_m):
        eff.append(("elastic_bearings", {"compliance_m_N": 1 / p.bearing_k_N_m}))
    if p.speed_factor != 1:
        eff.append(("speed_error", {"speed_factor": p.speed_factor}))
    if p.mass_fraction:
        eff.append(("train_mass", {"mass_fraction": p.mass_fraction}))
    if p.sprung_fraction:
        eff.append(
            (
                "vehicle_suspension",
                {
                    "sprung_fraction": p.sprung_fraction,
                    "body_freq_Hz": p.body_freq_Hz,
                    "body_zeta": p.body_zeta,
                },
            )
        )
    return eff


def against_model(names: tuple[str, ...]) -> dict:
    """Each case's FE record against our model with the same effects at their true values."""
    out = {}
    for name in names:
        p = CASES[name].physics
        w = noise_free(p)
        t = np.arange(len(w)) / FS_HZ
        row = {"peak_um": float(-w.min() * 1e6), "effects": [str(e) for e in model_effects(name)]}
        for label, extra, dx in (
            ("default_dx", [], None),
            ("dx_over_4", [], 19.85 / 320),
            ("ballast_coupling_dx_over_4", ["ballast_coupling"], 19.85 / 320),
        ):
            try:
                m = our_model(model_effects(name) + extra, dx)
                ours = m.simulate(t, {"base.t_entry_s": T_ENTRY_S})[0]
            except Exception as exc:  # an effect combination our model refuses
                row[label] = {"error": str(exc)}
                continue
            row[label] = {**_diff(w, ours), "model_peak_um": float(-ours.min() * 1e6)}
        out[name] = row
    return out


MODEL_CASES = (
    "none_s00",
    "damping_2",
    "damping_6",
    "axle_loads",
    "bearings_5e9",
    "speed_high_4",
    "speed_low_3",
    "train_mass",
    "sprung",
    "gap",
    "three",
    "damping_speed",
)


def main(argv: list[str] | None = None) -> int:
    """Print the measurements as JSON."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=("damping", "convergence", "model"), action="append")
    ap.add_argument("--cases", nargs="*", default=list(MODEL_CASES))
    args = ap.parse_args(argv)
    parts = args.only or ["damping", "convergence", "model"]
    out: dict = {}
    if "model" in parts:
        out["against_model"] = against_model(tuple(args.cases))
        print(json.dumps(out, indent=1), flush=True)
    if "damping" in parts:
        out["damping"] = damping()
        print(json.dumps(out["damping"], indent=1), flush=True)
    if "convergence" in parts:
        names = tuple(c for c in args.cases if c in CONVERGENCE_CASES) or CONVERGENCE_CASES
        out["convergence"] = convergence(names)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
