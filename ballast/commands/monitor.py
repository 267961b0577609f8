"""``ballast monitor STRUCTURE``: what changed between a structure's campaigns
(docs/monitoring.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ballast.output import InputError, add_store_argument, emit_json
from pipeline.monitoring.compare import ALPHA
from stages.monitor import MonitorSettings, monitor
from storage.delta import Store


def _fmt(name: str, v: float | None) -> str:
    if v is None:
        return "-"
    if name == "zeta1":
        return f"{100 * v:.2f} %"
    return f"{v:.4g}"


def _print_campaigns(out: dict) -> None:
    print(f"structure {out['structure']}: {len(out['campaigns'])} campaign(s)")
    for c in out["campaigns"]:
        t = "-" if c["deck_temperature_C"] is None else f"{c['deck_temperature_C']:g} C"
        comp = c["bearing_compliance_m_N"]
        print(
            f"  {c['campaign_id']:<20} {c['date'] or '-':<10} {t:>7}  f1 {_fmt('f', c['f1_Hz'])} "
            f"Hz  zeta1 {_fmt('zeta1', c['zeta1'])}  {c['supports']:<16} EI "
            f"{_fmt('EI', c['EI_Nm2'])} +- {_fmt('EI', c['EI_Nm2_std'])} N m^2"
            + ("" if comp is None else f"  compliance {comp:.3g} m/N")
        )


def _print_changes(out: dict) -> None:
    print(f"changes (family-wise false-alarm level {out['alpha']:g}, |z| > {out['z_crit']:.2f}):")
    for p in out["changes"]:
        named = ", ".join(p["changed"]) or "nothing"
        print(f"  {p['from']} -> {p['to']} ({p['kind']}): {p['verdict']}: {named}")
        for q in p["params"]:
            if q["real"]:
                print(
                    f"      {q['name']}: {q['before']:.4g} -> {q['after']:.4g}, change "
                    f"{q['delta']:+.3g} +- {q['delta_std']:.2g} (z {q['z']:+.1f})"
                )
        for note in p["notes"]:
            print(f"      note: {note}")


def cmd_monitor(args: argparse.Namespace) -> int:
    """Compare every campaign of a structure; writes ``results/changes``."""
    if not 0 < args.alpha < 1:
        raise InputError(f"--alpha: a false-alarm level between 0 and 1, got {args.alpha}")
    settings = MonitorSettings(
        alpha=args.alpha, temperature=not args.no_temperature, passages=not args.no_passages
    )
    result = monitor(Store(args.store), args.structure, settings)
    out = result.as_json()
    if args.report:
        from stages.report_monitor import write_monitor_page

        out["report"] = str(write_monitor_page(result, Path(args.report)).resolve())
    if args.json:
        emit_json(out)
        return 0
    _print_campaigns(out)
    for name, t in out["trends"].items():
        how = f"{100 * t['slope_rel_per_K']:+.3f} %/K" if t["identified"] else "not identified"
        print(f"  temperature trend of {name}: {how} ({t['note']})")
    _print_changes(out)
    if args.report:
        print(f"monitoring page: {out['report']}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``monitor``."""
    p = sub.add_parser("monitor", help="what changed between a structure's campaigns")
    p.add_argument("structure", help="[campaign] structure of the campaigns' manifests")
    add_store_argument(p)
    p.add_argument(
        "--alpha",
        type=float,
        default=ALPHA,
        help=f"family-wise false-alarm level per pair of campaigns (default {ALPHA})",
    )
    p.add_argument(
        "--no-temperature",
        action="store_true",
        help="ignore the manifests' deck temperatures (no temperature trend)",
    )
    p.add_argument(
        "--no-passages",
        action="store_true",
        help="skip the passage evidence (the earlier campaign's beam on the later's passage)",
    )
    p.add_argument("--report", help="write the monitoring page (HTML) to this file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_monitor)
