"""``ballast calibrate CAMPAIGN_ID (--passage ID | --all [--joint]) --model MODEL.toml`` and
``ballast simulate``.

Calibration: differential evolution then least squares, the Richardson step, curvature
standard deviations and an identifiability verdict per parameter
(pipeline/calibration/fit.py); writes ``calibrations`` and ``ledger`` rows and the measured /
simulated / residual figure of each passage.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ballast.model_checks import check_model
from ballast.output import (
    InputError,
    add_store_argument,
    emit_json,
    nonnegative_int,
    output_file,
)
from pipeline.physics.model_file import load_model_version
from stages.passages import (
    CalibrationSettings,
    calibrate_passage,
    calibrate_passages_jointly,
    open_passage,
)
from stages.simulate import simulate_passage
from storage.delta import Store
from storage.raw import campaign_manifest


def _print(entry: dict) -> None:
    ratio = entry["error"] / entry["noise_floor"]
    print(
        f"passage {entry['passage']} model {entry['model_version'][:12]}: Eq. 25 error "
        f"{entry['error']:.5f} = {ratio:.2f} x the noise floor {entry['noise_floor']:.5f}; "
        f"Eq. 19 cosine {entry['correlation']:.5f}"
    )
    for note in entry["notes"]:
        print(f"    note: {note}")
    for k in entry["fitted"]:
        v = entry["params"][k]
        flag = "identifiable" if v["identifiable"] else "NOT identifiable"
        std = v["std"] if v["std"] is not None else float("nan")
        print(f"    {k:<30} {v['value']:.6g} +- {std:.2g}   {flag}")
        if not v["identifiable"] and v["reason"]:
            print(f"        {v['reason']}")
    print(f"    figure: {entry['figure']}")


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Calibrate one passage, all of them, or all of them jointly."""
    store = Store(args.store)
    if args.joint and not args.all:
        raise InputError("--joint needs --all (a joint fit spans the passages)")
    manifest = campaign_manifest(store, args.campaign)
    check_model(load_model_version(args.model), manifest.bridge.span_m)
    ids = [p.id for p in manifest.passages] if args.all else [args.passage]
    jobs = [open_passage(store, args.campaign, pid, args.model) for pid in ids]
    settings = CalibrationSettings(seed=args.seed)
    if args.joint:
        shared, out = calibrate_passages_jointly(jobs, settings)
    else:
        out = [calibrate_passage(j, settings)[1] for j in jobs]
    result: dict = {"passages": out} if args.all else dict(out[0])
    if args.joint:
        result["shared"] = shared
    if args.json:
        emit_json(result)
        return 0
    if args.joint:
        print(f"joint calibration over {len(out)} passages; shared: {', '.join(shared)}")
    for entry in out:
        _print(entry)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast calibrate`` and ``ballast simulate``."""
    p = sub.add_parser("calibrate", help="calibrate a model version against passages")
    p.add_argument("campaign")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--passage", help="passage id")
    g.add_argument("--all", action="store_true", help="every passage of the campaign")
    p.add_argument(
        "--joint",
        action="store_true",
        help="with --all: share the structural parameters across passages",
    )
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, help="seed of the global search (default 0)"
    )
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("simulate", help="simulate a passage with a model version")
    p.add_argument("campaign")
    p.add_argument("--passage", required=True, help="passage id")
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    add_store_argument(p)
    p.add_argument(
        "--out", type=output_file, required=True, help="FILE.parquet: t_s and w_m at each laser"
    )
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate a passage with a model version; aligned to the record when it was calibrated."""
    sim = simulate_passage(Store(args.store), args.campaign, args.passage, args.model)
    out = sim.write(Path(args.out))
    print(
        f"{out}: {sim.table.num_rows} samples at {', '.join(sim.lasers)}; "
        f"{'aligned to the calibrated record' if sim.aligned else 'not calibrated: t_entry at 0'}"
    )
    return 0
