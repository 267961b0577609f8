"""Know the track reference: its convergence, and how far our base model is from it.

    python -m tests.track_reference.measure --only convergence [--cases none damping_2 ...]
    python -m tests.track_reference.measure --only model [--no-fit]

Convergence: the FE's noise-free midspan record at (80 elements, 0.1 ms), the committed one,
against (160 elements, 0.1 ms) and (80 elements, 0.05 ms); max and rms differences (um).

Model: for the nothing-hidden record, the FE's noise-free midspan deflection against the
product's base model (``BridgeCase.for_passage`` from the case's manifest, ``Model(case, [])``
with the lumped junction loads, and ``Model(case, [("axle_loads", {})])``) at the true EI and
entry time; then the base model calibrated (EI, t_entry, offset) on the noisy record, to show
the best it can do.  This file may use product code: it measures.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from tests.track_reference import generate as g

CONVERGENCE_CASES = ("none_s00", "damping_2", "bearings_5e9", "sprung", "train_mass")


def _stats(a: np.ndarray, b: np.ndarray) -> dict:
    d = (np.asarray(a, float) - np.asarray(b, float)) * 1e6
    return {"max_um": float(np.abs(d).max()), "rms_um": float(np.sqrt(np.mean(d**2)))}


def convergence(cases, baseline_dir=None) -> dict:
    out = {}
    for name in cases:
        case = g.CASES[name]
        stored = g.DATA / name / "w_true.npy"
        kept = Path(baseline_dir) / f"{name}.npy" if baseline_dir else None
        if kept is not None and kept.exists():
            base = np.load(kept).astype(float)
        elif stored.exists():
            base = np.load(stored).astype(float)
        else:
            base = g.noise_free(case.physics)
        res = {}
        for label, p in (
            ("160_elements", replace(case.physics, n_deck=160)),
            ("dt_0.05ms", replace(case.physics, dt_s=5e-5)),
        ):
            t0 = time.time()
            w = g.noise_free(p, len(base))
            res[label] = {**_stats(w, base), "seconds": round(time.time() - t0, 1)}
            print(name, label, res[label], flush=True)
        out[name] = res
    return out


def model_distance(fit: bool = True) -> dict:
    from pipeline.ingest.campaign import read_campaign
    from pipeline.physics.model import BridgeCase, Model
    from pipeline.signal.passage import campaign_record

    folder = g.DATA / "none_s00"
    truth = json.loads((folder / "truth.json").read_text())
    campaign = read_campaign(folder / "campaign")
    rec = campaign_record(campaign, "P1")
    w_fe = np.load(folder / "w_true.npy").astype(float)
    EI = truth["params"]["base.EI_Nm2"]
    t_entry = truth["params"]["base.t_entry_s"]
    case = BridgeCase.for_passage(campaign.manifest, "P1", EI, (rec.x_m,))
    out = {"fe_peak_um": float(-w_fe.min() * 1e6)}
    models = {"lumped": Model(case, []), "axle_loads": Model(case, [("axle_loads", {})])}
    coupled = Model(
        case,
        [
            ("axle_loads", {}),
            ("ballast_coupling", {"kf_Pa": g.STRUCTURE.kf_Pa, "cf_Pas": g.STRUCTURE.cf_Pas}),
        ],
    )
    for label, model in {**models, "axle_loads+ballast_coupling": coupled}.items():
        w = model.simulate(rec.t_s, {"base.t_entry_s": t_entry, "base.offset_m": 0.0})[0]
        out[f"{label}_true"] = {**_stats(w_fe, w), "model_peak_um": float(-w.min() * 1e6)}
        print(label, "at the truth:", out[f"{label}_true"], flush=True)
    if fit:
        from pipeline.calibration.fit import calibrate

        for label, model in models.items():
            t0 = time.time()
            cal = calibrate(
                model, rec, fit=["base.EI_Nm2", "base.t_entry_s", "base.offset_m"], identify=False
            )
            w = np.asarray(cal.simulated_m).reshape(-1)[: len(w_fe)]
            vals = {k: cal.values[k] for k in ("base.EI_Nm2", "base.t_entry_s", "base.offset_m")}
            out[f"{label}_calibrated"] = {
                "values": vals,
                "EI_rel_error": vals["base.EI_Nm2"] / EI - 1,
                "t_entry_error_ms": (vals["base.t_entry_s"] - t_entry) * 1e3,
                "error": cal.error,
                "noise_floor": cal.noise_floor,
                "vs_fe_noise_free": _stats(w_fe + truth["params"]["base.offset_m"], w),
                "vs_record": _stats(rec.w_m, w),
                "seconds": round(time.time() - t0, 1),
            }
            print(label, "calibrated:", out[f"{label}_calibrated"], flush=True)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--only", choices=["convergence", "model"])
    ap.add_argument("--cases", nargs="*", default=list(CONVERGENCE_CASES))
    ap.add_argument("--no-fit", action="store_true")
    ap.add_argument("--baseline-dir", help="saved (80 elements, 0.1 ms) records, <case>.npy")
    args = ap.parse_args(argv)
    res = {}
    if args.only in (None, "model"):
        res["model"] = model_distance(fit=not args.no_fit)
    if args.only in (None, "convergence"):
        res["convergence"] = convergence(args.cases, args.baseline_dir)
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
