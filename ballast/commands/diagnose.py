"""``ballast diagnose``, ``ballast model add`` and ``ballast ledger``: see where a model fails,
add the effect the diagnosis names, and watch the error fall version after version."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ballast.output import (
    InputError,
    add_store_argument,
    emit_json,
    output_file,
    positive_int,
)
from pipeline.calibration.parallel import default_workers
from pipeline.diagnosis.loop import add_effect
from pipeline.physics.model_file import load_model_version
from pipeline.report.figures import plot_ledger
from stages.passages import DiagnosisSettings, diagnose_passage, open_passage
from storage.delta import Store
from storage.files import figure_path, write_text_via_temporary
from storage.rows import campaign_rows, latest_per, written_order


def cmd_diagnose(args: argparse.Namespace) -> int:
    """Diagnose one passage under one model version (calibrating it first if needed)."""
    store = Store(args.store)
    job = open_passage(store, args.campaign, args.passage, args.model)
    settings = DiagnosisSettings(time_varying=not args.no_time_stepping, workers=args.workers)
    result = diagnose_passage(job, settings)
    d, cal, figure = result.diagnosis, result.calibration, result.figure
    out = {
        "passage": job.passage.id,
        "model_version": job.version.version_id,
        **result.entry,
        "notes": result.notes + cal.notes + d.notes,
        "figure": str(figure),
    }
    if args.json:
        emit_json(out)
        return 0
    for note in out["notes"]:
        print(f"note: {note}")
    print(
        f"passage {job.passage.id}, model {job.version.name} ({job.version.version_id}): "
        f"error {d.error:.4g} = {d.error / d.noise_floor:.2f} x the noise floor "
        f"{d.noise_floor:.4g}; Eq. 19 cosine {d.correlation:.5f}"
    )
    worst = sorted((w for w in d.windows if math.isfinite(w.error)), key=lambda w: -w.error)[:3]
    print("  where: " + ", ".join(f"{w.name} {w.error / w.noise_floor:.2f}x" for w in worst))
    print("  bands: " + ", ".join(f"{b.name} {b.error:.3g}" for b in d.bands))
    print("  candidates (best first):")
    for c in d.candidates[:5]:
        refit = f", refit error {c.refit_error:.4g}" if math.isfinite(c.refit_error) else ""
        print(f"    {c.effect:<22} score {c.score:.3g} (p {c.p_value:.2g}){refit}")
    print(f"  verdict: {d.verdict}: {d.reason}")
    if d.verdict not in ("none", "unexplained"):
        print(f"  next: ballast model add {args.model} {d.verdict}")
    print(f"  figure: {figure}")
    return 0


def cmd_model_add(args: argparse.Namespace) -> int:
    """Write the next model version: the parent's effects plus ``effect``, its parameters
    set to be fitted."""
    parent = load_model_version(args.model)
    out = Path(args.out or args.model.with_name(f"{args.model.stem}+{args.effect}.toml"))
    child, text = add_effect(parent, args.effect, out)
    write_text_via_temporary(out, text)
    result = {
        "model": str(out),
        "model_version": child.version_id,
        "parent": parent.version_id,
        "added": args.effect,
        "name": child.name,
    }
    if args.json:
        emit_json(result)
    else:
        print(
            f"{out}: model {result['model_version']} = {parent.version_id} + {result['added']} "
            f"(its parameters fitted); next: ballast calibrate ... --model {out}"
        )
    return 0


def cmd_ledger(args: argparse.Namespace) -> int:
    """Error per model version per passage."""
    store = Store(args.store)
    rows = written_order(campaign_rows(store, "ledger", args.campaign))
    if not rows:
        raise InputError(f"campaign {args.campaign!r} has no ledger rows: run ballast calibrate")
    cals = latest_per(store, "calibrations", args.campaign, "passage")
    floors = {passage: r["noise_floor"] for (passage,), r in cals.items()}
    rows.sort(key=lambda r: r["passage"])  # stable: each passage's rows stay in written order
    figure = plot_ledger(rows, figure_path(store, args.campaign, "ledger"), noise_floor=floors)
    out_rows = [
        {
            "passage": r["passage"],
            "model_version": r["model_version"],
            "model_name": r["model_name"],
            "parent": r["parent"],
            "error": r["error"],
            "correlation": r["correlation"],
            "created_at": r["created_at"].isoformat(),
        }
        for r in rows
    ]
    if args.json:
        emit_json({"campaign": args.campaign, "rows": out_rows, "figure": str(figure)})
        return 0
    for pid in sorted({r["passage"] for r in out_rows}):
        print(f"passage {pid} (noise floor {floors.get(pid, float('nan')):.4g}):")
        for r in (x for x in out_rows if x["passage"] == pid):
            print(
                f"  {r['model_version']}  {r['model_name'] or '':<40} error {r['error']:.4g}  "
                f"parent {r['parent'] or '-'}"
            )
    print(f"figure: {figure}")
    return 0


def add_parsers(sub: argparse._SubParsersAction, model_sub: argparse._SubParsersAction) -> None:
    """Register ``ballast diagnose``, ``ballast ledger`` and ``ballast model add``."""
    p = sub.add_parser("diagnose", help="where a model fails on a passage, and what is missing")
    p.add_argument("campaign")
    p.add_argument("--passage", required=True, help="passage id")
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    p.add_argument(
        "--no-time-stepping",
        action="store_true",
        help="leave train_mass and vehicle_suspension out of the candidates (a refit costs "
        "a minute each)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=default_workers(),
        help="processes the refits are spread over (default: the CPUs, here %(default)s)",
    )
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_diagnose)
    p = sub.add_parser("ledger", help="error per model version per passage")
    p.add_argument("campaign")
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_ledger)
    a = model_sub.add_parser("add", help="write the next model version with one more effect")
    a.add_argument("model", type=Path, help="MODEL.toml")
    a.add_argument(
        "effect",
        help="effect name (ballast effects lists them), a pair 'a+b', or a held parameter "
        "to free (base.EI_Nm2)",
    )
    a.add_argument(
        "--out", type=output_file, help="NEW.toml (default: MODEL+EFFECT.toml beside it)"
    )
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=cmd_model_add)
