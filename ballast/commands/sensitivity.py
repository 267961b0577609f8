"""``ballast sensitivity CAMPAIGN_ID --passage ID --model MODEL.toml``: Sobol indices of the
model's fitted parameters (all but the record's entry time and offset) over their declared
bounds, for the peak deflection and the Eq. 19 cosine with the measured record (the paper's
Table 4 for a passage).  Writes ``sensitivity`` rows and a bar figure."""

from __future__ import annotations

import argparse
from pathlib import Path

from ballast.commands.passages import PassageJob, write_sensitivity
from ballast.output import InputError, add_store_argument, emit_json, progress_bar
from pipeline.calibration.sensitivity import Correlation, Peak, sobol_indices
from pipeline.calibration.space import ParameterSpace
from pipeline.physics.model import FAST, RECORD_KEYS
from pipeline.report.figures import plot_sobol
from pipeline.signal.passage import PassageError
from storage.delta import Store
from storage.raw import NotInStore


def cmd_sensitivity(args: argparse.Namespace) -> int:
    """Run the Sobol study of one passage and model version."""
    if args.n < 2 or args.n & (args.n - 1):
        raise InputError(f"--n must be a power of 2 >= 2 (Saltelli's scheme), got {args.n}")
    store = Store(args.store)
    try:
        job = PassageJob(store, args.campaign, args.passage, args.model)
    except (NotInStore, PassageError) as exc:
        raise InputError(str(exc)) from None
    out = sensitivity_stage(job, n=args.n, seed=args.seed, workers=args.workers)
    if args.json:
        emit_json(out)
        return 0
    print(
        f"passage {job.passage.id}, model {job.version.name}: {out['runs']} runs "
        + (
            "(at the calibrated values)"
            if out["aligned_to_calibration"]
            else "(not calibrated: declared values)"
        )
    )
    for name, d in out["outputs"].items():
        print(f"  {name}:")
        for k, v in sorted(d.items(), key=lambda kv: -kv[1]["ST"]):
            print(
                f"    {k:<30} S1 {v['S1']:+.3f} +- {v['S1_conf']:.3f}   "
                f"ST {v['ST']:.3f} +- {v['ST_conf']:.3f}"
            )
    print(f"  figure: {out['figure']}")
    return 0


def sensitivity_stage(
    job: PassageJob, *, n: int = 256, seed: int = 0, workers: int | None = None
) -> dict:
    """Sobol indices of a passage's fitted parameters (all but the record's entry time and
    offset) at its latest calibration; writes ``sensitivity`` rows and the bar figure; returns
    the ``ballast sensitivity --json`` object."""
    values = job.latest_calibration()
    fixed = dict(values or {})
    if values is None:
        fixed["base.t_entry_s"] = job.record.entry_guess_s() - 0.15
    keys = [p.key for p in job.model.parameters if p.fit and p.key not in RECORD_KEYS]
    if not keys:
        raise InputError(
            f"{job.version.spec.path}: no fitted parameter other than the entry time and offset"
        )
    space = ParameterSpace.from_model(job.model, keys)
    runs = n * (2 * space.dim + 2)
    with progress_bar(runs, f"Sobol, {runs} runs") as bar:
        result = sobol_indices(
            job.model.with_truncation(FAST),
            space,
            job.record.t_s,
            {"peak": Peak(), "correlation": Correlation(job.record.w_m)},
            n=n,
            seed=seed,
            fixed=fixed,
            workers=workers,
            progress=bar.update,
        )
    write_sensitivity(job, result.indices)
    figure = plot_sobol(
        result.indices,
        job.figure_path("sobol"),
        title=(
            f"{job.campaign} {job.passage.id}, model {job.version.name}: Sobol indices, "
            f"N = {n} ({result.runs} runs)"
        ),
    )
    return {
        "passage": job.passage.id,
        "model_version": job.version.version_id,
        "n": n,
        "runs": result.runs,
        "aligned_to_calibration": values is not None,
        "outputs": result.indices,
        "figure": str(figure),
    }


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast sensitivity``."""
    p = sub.add_parser("sensitivity", help="Sobol indices of a passage's model parameters")
    p.add_argument("campaign")
    p.add_argument("--passage", required=True, help="passage id")
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    p.add_argument("--n", type=int, default=256, help="Saltelli base sample, a power of 2")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="processes (default: every CPU)")
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sensitivity)
