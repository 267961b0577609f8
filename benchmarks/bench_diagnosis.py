"""Benchmark: one passage's diagnosis with the full effect library, against the calibration it
starts from (the baseline in the same run: a diagnosis should cost about as much as the fit).

A synthetic passage (pipeline/synth, truth on a grid of h/4, laser noise) with a hidden laser
drift; the model is base + bridge_damping with EI fitted.

Run by hand: ``python benchmarks/bench_diagnosis.py [--json]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from pipeline.calibration.fit import calibrate
from pipeline.diagnosis import diagnose
from pipeline.ingest.optoncdt import code_to_mm
from pipeline.physics.effects import ParamSetting
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import Train
from pipeline.signal.passage import passage_record
from pipeline.synth.campaign import (
    TRAIN_TABLES,
    PassageSpec,
    SynthSpec,
    default_lasers,
    laser_distances,
    simulate_passage,
)
from pipeline.synth.formats import laser_codes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    spec = SynthSpec()
    passage = PassageSpec(
        "P1",
        110.0,
        effects=(
            ("bridge_damping", {"zeta": 0.02}),
            ("sensor_drift", {"drift_m_s": 2e-6}),
        ),
    )
    t, w, _, _ = simulate_passage(spec, passage)
    lasers = default_lasers(spec)
    rng = np.random.default_rng(0)
    d = [code_to_mm(laser_codes(x), 50.0) for x in laser_distances(spec, lasers, w, rng)]
    t_ns = np.arange(len(t), dtype=np.int64) * 1_000_000
    rec = passage_record(
        [t_ns] * 2,
        [x / 1e3 for x in d],
        [x["y_m"] for x in lasers],
        [1, 1],
        [x["x_m"] for x in lasers],
    )
    train = Train.from_manifest(passage.train, TRAIN_TABLES[passage.train])
    case = BridgeCase(spec.span_m, spec.mass_kg_m, 1.3e11, train, 110 / 3.6, (rec.x_m,), spec.track)
    model = Model(
        case, ["bridge_damping"], base={"EI_Nm2": ParamSetting(1.3e11, True, (0.65e11, 1.95e11))}
    )
    t0 = time.perf_counter()
    cal = calibrate(model, rec, identify=False)
    t_cal = time.perf_counter() - t0
    t1 = time.perf_counter()
    diag = diagnose(model, rec, cal)
    t_diag = time.perf_counter() - t1
    out = {
        "calibration_s": t_cal,
        "diagnosis_s": t_diag,
        "ratio_to_calibration": t_diag / t_cal,
        "candidates": len(diag.candidates),
        "refitted": sum(np.isfinite(c.refit_error) for c in diag.candidates),
        "verdict": diag.verdict,
    }
    if args.json:
        print(json.dumps(out, default=float))
    else:
        print(
            f"diagnosis with {out['candidates']} candidates ({out['refitted']} refitted): "
            f"{t_diag:.1f} s; the calibration before it: {t_cal:.1f} s "
            f"(ratio {out['ratio_to_calibration']:.2f}); verdict {diag.verdict}"
        )


if __name__ == "__main__":
    main()
