"""Benchmark: the paper's Sobol study (Table 4, N = 1024 over 4 parameters, 10 240 runs) and one
passage's calibration, each against a baseline in the same run.

* Sobol: ours (truncated exact solver, ``FAST``, on every core) against the same runs on the
  untruncated exact solver on one core (timed on 256 runs and scaled), and against scipy's RK45
  per run (its time per simulated second from ``bench_ttbi.py``'s method, on a 0.3 s window).
* Calibration: ``calibrate`` (differential evolution, least squares, Richardson step, curvature
  and the identifiability study) on the sample campaign's P1 with base + bridge_damping, against
  the same number of model evaluations on the untruncated solver.

Run by hand: ``python benchmarks/bench_calibration.py [--n 1024] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import scipy.integrate

from pipeline.calibration.fit import calibrate
from pipeline.calibration.paper_study import T_ENTRY_S, TABLE2, paper_model, study_axis, table4
from pipeline.ingest.campaign import read_campaign
from pipeline.physics.effects import ParamSetting
from pipeline.physics.lti import state_matrices
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import nodal_loads
from pipeline.signal.passage import campaign_record


def sobol(n: int) -> dict:
    t0 = time.perf_counter()
    result = table4(n, workers=os.cpu_count())
    ours = time.perf_counter() - t0
    model = paper_model()
    t = study_axis(model, 200.0)
    rng = np.random.default_rng(0)
    keys = list(TABLE2)
    lo = np.array([TABLE2[k][0] for k in keys])
    hi = np.array([TABLE2[k][1] for k in keys])
    rows = lo + rng.random((256, len(keys))) * (hi - lo)
    t1 = time.perf_counter()
    for r in rows:
        model.simulate(t, {"base.t_entry_s": T_ENTRY_S, **dict(zip(keys, r, strict=True))})
        model._solvers.clear()
    exact_per_run = (time.perf_counter() - t1) / len(rows)
    rk45_per_run = _rk45_seconds_per_run(model, t)
    return {
        "runs": result.runs,
        "seconds": ours,
        "ms_per_run": 1e3 * ours / result.runs,
        "untruncated_one_core_seconds": exact_per_run * result.runs,
        "speedup_vs_untruncated": exact_per_run * result.runs / ours,
        "rk45_seconds": rk45_per_run * result.runs,
        "speedup_vs_rk45": rk45_per_run * result.runs / ours,
        "indices": result.indices,
    }


def _rk45_seconds_per_run(model, t: np.ndarray, window_s: float = 0.3) -> float:
    """RK45 (rtol 1e-6, atol 1e-9) on the first ``window_s`` after the train reaches the span,
    scaled to the whole axis."""
    v = model.values({"base.t_entry_s": T_ENTRY_S})
    system = model.system(v)
    a, g = state_matrices(system)
    lc = model.load_case(v)
    forces = lc.forces

    def rhs(tt, z):
        u = nodal_loads(forces, lc.speed_m_s, np.array([tt - T_ENTRY_S]), model.grid.x_nodes)[:, 0]
        return a @ z + g @ u

    t_a = T_ENTRY_S
    t0 = time.perf_counter()
    scipy.integrate.solve_ivp(
        rhs, (t_a, t_a + window_s), np.zeros(a.shape[0]), rtol=1e-6, atol=1e-9
    )
    return (time.perf_counter() - t0) / window_s * (t[-1] - t[0])


def calibration() -> dict | None:
    folder = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "sample-campaign"
    if not folder.is_dir():
        return None
    c = read_campaign(folder)
    rec = campaign_record(c, "P1")
    case = BridgeCase.for_passage(c.manifest, "P1", 1.30e11, (rec.x_m,))
    model = Model(
        case, ["bridge_damping"], base={"EI_Nm2": ParamSetting(1.30e11, True, (0.65e11, 1.95e11))}
    )
    t0 = time.perf_counter()
    cal = calibrate(model, rec)
    ours = time.perf_counter() - t0
    t1 = time.perf_counter()
    for z in np.linspace(0.01, 0.03, 8):
        model.simulate(rec.t_s, {"bridge_damping.zeta": z, "base.t_entry_s": 3.0})
        model._solvers.clear()
    per_eval = (time.perf_counter() - t1) / 8
    return {
        "seconds": ours,
        "model_evaluations": cal.nfev,
        "untruncated_seconds_same_evaluations": per_eval * cal.nfev,
        "speedup_vs_untruncated": per_eval * cal.nfev / ours,
        "error_over_noise_floor": cal.error / cal.noise_floor,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = {"sobol": sobol(args.n), "calibration": calibration()}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    s = out["sobol"]
    print(
        f"Sobol: {s['runs']} runs in {s['seconds']:.1f} s ({s['ms_per_run']:.2f} ms per run); "
        f"untruncated on one core {s['untruncated_one_core_seconds']:.0f} s "
        f"({s['speedup_vs_untruncated']:.1f}x); RK45 {s['rk45_seconds']:.3g} s "
        f"({s['speedup_vs_rk45']:.3g}x)"
    )
    for o, d in s["indices"].items():
        for k, v in d.items():
            print(
                f"  {o:<12} {k:<26} S1 {v['S1']:+.3g} +- {v['S1_conf']:.2g}  "
                f"ST {v['ST']:.3g} +- {v['ST_conf']:.2g}"
            )
    c = out["calibration"]
    if c:
        print(
            f"calibration (sample campaign P1, base + bridge_damping): {c['seconds']:.1f} s, "
            f"{c['model_evaluations']} evaluations; untruncated "
            f"{c['untruncated_seconds_same_evaluations']:.0f} s "
            f"({c['speedup_vs_untruncated']:.1f}x); "
            f"error / noise floor {c['error_over_noise_floor']:.3f}"
        )


if __name__ == "__main__":
    main()
