"""Benchmark: one simulation of the held track on a new parameter set under the truncated solver
(``FAST``), the modes below 200 Hz by Arnoldi (pipeline/physics/modal_below.py) against the
dense eigensolution of the same system (the baseline, in the same run, interleaved).

The track reference set's campaign ``bearings_5e9`` (tests/track_reference): the real axles,
``held_track`` on its embankment, ``elastic_bearings`` at 2e-10 m/N; 10 548 samples at 1 kHz.
Each run changes EI, so every simulation builds its solver anew, as a finite-difference
Jacobian's columns do.  CPU time per simulation (``time.process_time``), median over rounds.

Run by hand: ``python benchmarks/bench_held.py [--json] [--rounds N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import pipeline.physics.lti as lti
from pipeline.diagnosis.loop import version_from_text
from pipeline.physics.model import FAST
from tests.support.track_cases import open_case

MODEL = """name = "held"
[base]
EI_Nm2 = { fit = true }
[effects.axle_loads]
[effects.held_track]
[effects.elastic_bearings]
compliance_m_N = 2e-10
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp())
    tc = open_case("bearings_5e9", folder / "store")
    model = version_from_text(MODEL, folder / "held.toml").build(tc.case).with_truncation(FAST)
    v = model.values()
    partial = lti.modes_below
    times: dict[str, list[float]] = {"partial": [], "dense": []}
    outputs = {}
    step = 0
    for _ in range(args.rounds):
        for name in ("partial", "dense"):
            lti.modes_below = partial if name == "partial" else (lambda *a: None)
            step += 1
            values = {**v, "base.EI_Nm2": v["base.EI_Nm2"] * (1 + 1e-4 * step)}
            t0 = time.process_time()
            for k in range(3):
                outputs[name] = model.simulate(tc.record.t_s, {**values, "base.offset_m": k})[0]
                model._solvers.clear()
            times[name].append((time.process_time() - t0) / 3)
    lti.modes_below = partial
    same = {**v, "base.EI_Nm2": v["base.EI_Nm2"] * 1.01}
    y_partial = model.simulate(tc.record.t_s, same)[0]
    model._solvers.clear()
    lti.modes_below = lambda *a: None
    y_dense = model.simulate(tc.record.t_s, same)[0]
    lti.modes_below = partial
    out = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "partial_s": statistics.median(times["partial"]),
        "dense_s": statistics.median(times["dense"]),
        "max_difference_m": float(np.abs(y_partial - y_dense).max()),
    }
    out["ratio"] = out["dense_s"] / out["partial_s"]
    print(json.dumps(out) if args.json else "\n".join(f"{k}: {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
