"""``ballast sensitivity CAMPAIGN_ID --passage ID --model MODEL.toml``: parse, run the
sensitivity stage (stages/sensitivity.py: Sobol indices of the model's fitted parameters), print
the indices.  Writes ``sensitivity`` rows and a bar figure."""

from __future__ import annotations

import argparse
from pathlib import Path

from ballast.output import (
    InputError,
    add_store_argument,
    emit_json,
    nonnegative_int,
    positive_int,
    power_of_two,
    progress_bar,
)
from pipeline.signal.passage import PassageError
from stages.jobs import PassageJob
from stages.sensitivity import SensitivitySettings, sensitivity, sobol_runs
from storage.delta import Store
from storage.raw import NotInStore


def cmd_sensitivity(args: argparse.Namespace) -> int:
    """Run the Sobol study of one passage and model version."""
    settings = SensitivitySettings(n=args.n, seed=args.seed, workers=args.workers)
    try:
        job = PassageJob(Store(args.store), args.campaign, args.passage, args.model)
    except (NotInStore, PassageError) as exc:
        raise InputError(str(exc)) from None
    runs = sobol_runs(job, settings)
    with progress_bar(runs, f"Sobol, {runs} runs") as bar:
        out = sensitivity(job, settings, progress=bar.update)
    if args.json:
        emit_json(out.as_json())
        return 0
    aligned = (
        "(at the calibrated values)"
        if out.aligned_to_calibration
        else ("(not calibrated: declared values)")
    )
    print(f"passage {out.passage}, model {job.version.name}: {out.runs} runs {aligned}")
    for name, d in out.outputs.items():
        print(f"  {name}:")
        for k, v in sorted(d.items(), key=lambda kv: -kv[1]["ST"]):
            print(
                f"    {k:<30} S1 {v['S1']:+.3f} +- {v['S1_conf']:.3f}   "
                f"ST {v['ST']:.3f} +- {v['ST_conf']:.3f}"
            )
    print(f"  figure: {out.figure}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast sensitivity``."""
    p = sub.add_parser("sensitivity", help="Sobol indices of a passage's model parameters")
    p.add_argument("campaign")
    p.add_argument("--passage", required=True, help="passage id")
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    p.add_argument("--n", type=power_of_two, default=256, help="Saltelli base sample, a power of 2")
    p.add_argument("--seed", type=nonnegative_int, default=0)
    p.add_argument(
        "--workers", type=positive_int, default=None, help="processes (default: every CPU)"
    )
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sensitivity)
