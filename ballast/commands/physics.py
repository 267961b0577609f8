"""``ballast effects``, ``ballast model check`` and ``ballast velocity-study``."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ballast.commands import diagnose
from ballast.commands.passages import find_passage, passage_case
from ballast.model_checks import check_model
from ballast.output import (
    InputError,
    SpeedGrid,
    add_store_argument,
    damping_ratio,
    emit_json,
    progress_bar,
)
from pipeline.physics import paper
from pipeline.physics.effects import registered_effects
from pipeline.physics.effects.contract import check_effect
from pipeline.physics.model import Model
from pipeline.physics.model_file import check_base, load_model_version
from pipeline.physics.velocity import DEFAULT_ZETAS, PAPER_SPEEDS_KMH, velocity_study
from storage.delta import Store
from storage.raw import campaign_manifest


def cmd_effects(args: argparse.Namespace) -> int:
    """List the registered effects and their declared parameters."""
    effects = [e.describe() for e in registered_effects()]
    if args.json:
        emit_json({"effects": effects})
        return 0
    for e in effects:
        print(f"{e['name']}  [{e['category']}]  {e['summary']}")
        for p in e["params"]:
            neutral = "inf" if p["neutral_is_infinite"] else f"{p['neutral']:g}"
            lo, hi = p["bounds"]
            print(
                f"    {p['name']:<16} {p['unit']:<8} default {p['default']:<10g} "
                f"neutral {neutral:<6} bounds [{lo:g}, {hi:g}]"
            )
        print(f"    signature: {e['signature']}")
    return 0


def cmd_model_check(args: argparse.Namespace) -> int:
    """Validate a model file and print its version id and resolved parameters."""
    version = load_model_version(args.model)
    check_base(version.spec.base, str(args.model))
    check_model(version, paper.paper_case().span_m)
    model = version.build(paper.paper_case()) if args.paper else None
    out = {
        "model": str(args.model),
        "name": version.name,
        "parent": version.parent,
        "model_version": version.version_id,
        "effects": [
            {"name": cls.name, "params": {k: vars(s) for k, s in settings.items()}}
            for cls, settings in version.effects
        ],
    }
    if model is not None:
        out["h_m"] = model.grid.h
    user = [cls for cls, _ in version.effects if not cls.builtin]
    out["contract"] = {cls.name: check_effect(cls, paper.paper_case()) for cls in user}
    broken = {k: v for k, v in out["contract"].items() if v}
    if broken:
        raise InputError(
            f"{args.model}: user effect(s) break the contract: "
            + "; ".join(f"{k}: {', '.join(v)}" for k, v in broken.items())
        )
    if args.json:
        emit_json(out)
        return 0
    print(f"{args.model}: model {version.version_id} ({version.name or 'unnamed'})")
    for name in out["contract"]:
        print(f"  user effect {name}: keeps the contract")
    for e in out["effects"]:
        print(
            f"  {e['name']}: "
            + ", ".join(
                f"{k}={s['value']:g}{' (fit)' if s['fit'] else ''}" for k, s in e["params"].items()
            )
        )
    return 0


def cmd_velocity_study(args: argparse.Namespace) -> int:
    """DAF against speed for several damping ratios (the paper's Fig. 13)."""
    case, where = paper.paper_case(), "paper's case"
    if args.campaign or args.passage:
        if not (args.campaign and args.passage):
            raise InputError("--campaign and --passage go together")
        store = Store(args.store)
        manifest = campaign_manifest(store, args.campaign)  # NotInStore: exit 2
        p = find_passage(manifest, args.campaign, args.passage)
        case = passage_case(store, args.campaign, manifest, p, (manifest.bridge.span_m / 2,))
        where = f"campaign {args.campaign}, passage {args.passage} ({p.train})"
    if args.model:
        model = load_model_version(args.model).build(case)
    else:
        model = Model(case)
    speeds = (
        PAPER_SPEEDS_KMH
        if args.speeds is None
        else np.arange(args.speeds[0], args.speeds[1] + 1e-9, args.speeds[2])
    )
    zetas = DEFAULT_ZETAS if args.zeta is None else tuple(args.zeta)
    with progress_bar(len(speeds) * len(zetas), "velocity study") as bar:
        study = velocity_study(
            model, zetas=zetas, speeds_kmh=speeds, progress=lambda done, total: bar.update(1)
        )
    if args.plot:
        from pipeline.report.figures import plot_velocity_study

        plot_velocity_study(study, args.plot, mark_speed_kmh=case.speed_m_s * 3.6)
    if args.json:
        emit_json({**study.as_dict(), "h_m": model.grid.h, "plot": args.plot})
        return 0
    print(
        f"velocity study, {where}: f1 = {study.f1_Hz:.4f} Hz, L_v = {study.L_v_m:g} m, "
        f"static peak {study.static_max_m * 1e3:.4f} mm at x = {study.x_m:.3f} m "
        f"(h = {model.grid.h:.5f} m)"
    )
    for c in study.curves:
        i = int(np.argmax(c.daf))
        print(
            f"  zeta {c.zeta:<5g} max DAF {c.daf[i]:7.3f} at {c.speed_kmh[i]:6.0f} km/h "
            f"(alpha {c.alpha[i]:.3f})"
        )
    if args.plot:
        print(f"figure: {Path(args.plot).resolve()}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register the physics subcommands."""
    p = sub.add_parser("effects", help="list the effect library")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_effects)

    p = sub.add_parser("model", help="model-version files")
    msub = p.add_subparsers(dest="model_command", required=True)
    c = msub.add_parser("check", help="validate a model file and print its version id")
    c.add_argument("model", type=Path, help="MODEL.toml")
    c.add_argument("--paper", action="store_true", help="also build it on the paper's case")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=cmd_model_check)
    diagnose.add_parsers(sub, msub)

    p = sub.add_parser("velocity-study", help="dynamic amplification against train speed")
    p.add_argument("--campaign", help="campaign id (needs an ingested campaign)")
    p.add_argument("--passage", help="passage id (its train, speed and EI from the store)")
    add_store_argument(p)
    p.add_argument("--model", type=Path, help="MODEL.toml (default: the base model)")
    p.add_argument(
        "--zeta", type=damping_ratio, nargs="+", help=f"damping ratios (default {DEFAULT_ZETAS})"
    )
    p.add_argument(
        "--speeds",
        nargs=3,
        action=SpeedGrid,
        metavar=("FROM", "TO", "STEP"),
        help="speed grid in km/h (default 5 1500 5)",
    )
    p.add_argument("--plot", help="write the figure (PNG) here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_velocity_study)
