"""Benchmark: the exact LTI solver against scipy's RK45 (and Radau) on the paper's case.

Table 3 bridge and track, dx = 0.5 m (40 intervals of 0.49625 m), the lumped train of
ARCHITECTURE.md section 3 at 110 km/h, 1000 Hz output at midspan; the bare beam (rigid layer)
and the TTBI with ``ballast_coupling`` at k_f = 490.49 MPa, c_f = 14.50 MPa s.  RK45 runs on a
shorter record and is compared per simulated second.  Accuracy: every solver against our exact
solver at 0.1 ms (the first-order hold is exact for a piecewise-linear load, so refining its
step converges to the continuous solution).

Run by hand: ``python benchmarks/bench_ttbi.py [--json] [--repeats N] [--rk45-seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

from pipeline.physics import paper
from pipeline.physics.lti import simulate_ivp
from pipeline.physics.model import Model
from pipeline.physics.trains import clearing_time_s, nodal_loads


def models() -> dict[str, Model]:
    case = paper.paper_case()
    return {
        "bare": Model(case, dx_m=paper.DX_M),
        "ttbi": Model(
            case,
            [("ballast_coupling", {"kf_Pa": paper.KF_PA, "cf_Pas": paper.CF_PAS})],
            dx_m=paper.DX_M,
        ),
    }


def time_exact(model: Model, t: np.ndarray, repeats: int) -> tuple[float, np.ndarray]:
    """Median wall time (s) of a full simulation: assembly, discretization, loads, run."""
    times = []
    for _ in range(repeats):
        model._solvers.clear()
        t0 = time.perf_counter()
        w = model.simulate(t)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), w[0]


def reference(model: Model, t: np.ndarray, sub: int = 10) -> np.ndarray:
    dt = (t[1] - t[0]) / sub
    fine = t[0] + dt * np.arange((len(t) - 1) * sub + 1)
    return model.simulate(fine)[0, ::sub]


def run_ivp(model: Model, t: np.ndarray, method: str) -> tuple[float, np.ndarray, int]:
    system = model.system()
    lc = model.load_case()
    forces = lc.forces
    x = model.grid.x_nodes

    def load(tt: float) -> np.ndarray:
        return nodal_loads(forces, lc.speed_m_s, [tt], x)[:, 0]

    c_out = np.hstack(
        [system.output_matrix(np.array([paper.MIDSPAN_M])), np.zeros((1, system.n_dofs))]
    )
    t0 = time.perf_counter()
    y, res = simulate_ivp(system, load, t, c_out, method=method, rtol=1e-6, atol=1e-9)
    return time.perf_counter() - t0, y[0], int(res.nfev)


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument(
        "--rk45-seconds",
        type=float,
        default=0.6,
        help="simulated seconds for RK45 and Radau (default 0.6)",
    )
    args = ap.parse_args()
    case = paper.paper_case()
    t_full = np.arange(
        0.0, clearing_time_s(case.train.lumped(), case.speed_m_s, case.span_m) + 1.0, 1e-3
    )
    n_short = round(args.rk45_seconds * 1000) + 1
    results: dict[str, dict[str, float]] = {}
    for name, model in models().items():
        med, w = time_exact(model, t_full, args.repeats)
        ref = reference(model, t_full)
        peak = float(np.abs(ref).max())
        t_short = t_full[:n_short]
        ref_short = ref[:n_short]
        row = {
            "median_ms": 1e3 * med,
            "simulated_s": float(t_full[-1] - t_full[0]),
            "exact_err_rel_peak": float(np.abs(w - ref).max() / peak),
            "peak_m": peak,
        }
        for method in ("RK45", "Radau"):
            wall, y, nfev = run_ivp(model, t_short, method)
            per_s = wall / (t_short[-1] - t_short[0])
            row[f"{method}_s_per_simulated_s"] = per_s
            row[f"{method}_err_rel_peak"] = float(np.abs(y - ref_short).max() / peak)
            row[f"{method}_nfev"] = nfev
            row[f"speedup_vs_{method}"] = per_s / (med / row["simulated_s"])
            row[f"max_rel_diff_vs_{method}"] = float(np.abs(y - w[:n_short]).max() / peak)
        results[name] = row
    machine = {
        "cpu": _cpu_name(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    summary = {
        "speedup_vs_rk45": results["ttbi"]["speedup_vs_RK45"],
        "speedup_vs_rk45_bare": results["bare"]["speedup_vs_RK45"],
        "max_rel_diff": max(results[k]["max_rel_diff_vs_RK45"] for k in results),
        "median_ms_bare": results["bare"]["median_ms"],
        "median_ms_ttbi": results["ttbi"]["median_ms"],
        "cases": results,
        "machine": machine,
    }
    if args.json:
        print(json.dumps(summary))
        return
    for name, r in results.items():
        print(
            f"{name}: exact {r['median_ms']:.1f} ms for {r['simulated_s']:.2f} s "
            f"(error {r['exact_err_rel_peak']:.1e} of the peak)"
        )
        for method in ("RK45", "Radau"):
            print(
                f"  {method:<5} {r[f'{method}_s_per_simulated_s']:8.2f} s per simulated s "
                f"({r[f'{method}_nfev']} evaluations), error {r[f'{method}_err_rel_peak']:.1e}, "
                f"speedup {r[f'speedup_vs_{method}']:.0f}x, "
                f"max diff {r[f'max_rel_diff_vs_{method}']:.1e} of the peak"
            )
    print(json.dumps({k: v for k, v in summary.items() if k not in ("cases",)}, indent=1))


if __name__ == "__main__":
    main()
