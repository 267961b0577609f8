"""Benchmark: ``ballast monitor`` on the first campaigns of the series (issue 24: five under
5 minutes), as a user runs it: per campaign ``ballast ingest``, ``ballast oma`` and ``ballast
update-beam`` into one store, then ``ballast monitor``; the baseline in the same run is the
per-campaign ``update-beam`` the monitor replaces (what a user reads side by side today). The
monitor runs twice: ``--no-passages`` (the modal comparison alone), then with the passage
evidence (the earlier campaign's beam aligned on both passages of every pair).

The series is tests/track_reference/series.py's (independent FE, 10 minutes of ambient record
per campaign); each campaign folder carries its passage (tests/monitoring/passage_data, one
train from the same FE), so the monitor's passage evidence runs where it is enabled. Every
command runs in this process through ``ballast.cli.main``; wall time (``time.perf_counter``)
and CPU time (``time.process_time``) per step. Beside the times it prints what the monitor
found against the generator's truth: per campaign EI and the bearings' compliance, per pair
what was named and what changed.

Run by hand: ``python benchmarks/bench_monitor.py [--campaigns N] [--json]``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from ballast.cli import main as ballast
from pipeline.monitoring.estimates import COMPLIANCE, EI
from tests.monitoring._series import structural_changes, truth
from tests.monitoring.series_passages import passage_campaign
from tests.track_reference import series


def _run(argv: list[str]) -> tuple[str, float, float]:
    """One ``ballast`` command in this process: its stdout, wall and CPU seconds."""
    out = io.StringIO()
    w0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(out):
        rc = ballast(argv)
    if rc != 0:
        raise SystemExit(f"ballast {' '.join(argv)}: exit {rc}")
    return out.getvalue(), time.perf_counter() - w0, time.process_time() - c0


def _steps(names: list[str], work: Path, store: Path) -> dict[str, list[float]]:
    """Ingest, identify and update every campaign; wall seconds per step and campaign."""
    times: dict[str, list[float]] = {"ingest": [], "oma": [], "update_beam": []}
    for name in names:
        folder = passage_campaign(name, work / "campaigns")
        cid = series.campaign_id(next(c for c in series.SERIES if c.name == name))
        for step, argv in (
            ("ingest", ["ingest", str(folder)]),
            ("oma", ["oma", cid]),
            ("update_beam", ["update-beam", cid, "--json"]),
        ):
            times[step].append(_run([*argv, "--store", str(store)])[1])
    return times


def _against_truth(out: dict) -> dict:
    """Per campaign EI and compliance against the truth, per pair named against changed."""
    ids = {series.campaign_id(c): c.name for c in series.SERIES}
    campaigns = []
    for c in out["campaigns"]:
        p = truth(ids[c["campaign_id"]])["params"]
        comp = c["bearing_compliance_m_N"]
        campaigns.append(
            {
                "campaign": c["campaign_id"],
                "supports": c["supports"],
                "EI_Nm2": c["EI_Nm2"],
                "EI_std_Nm2": c["EI_Nm2_std"],
                "EI_true_Nm2": p[EI],
                "EI_error": c["EI_Nm2"] / p[EI] - 1,
                "compliance_m_N": comp,
                "compliance_true_m_N": p[COMPLIANCE],
                "compliance_error": comp / p[COMPLIANCE] - 1 if comp and p[COMPLIANCE] else None,
            }
        )
    pairs = [
        {
            "from": q["from"],
            "to": q["to"],
            "kind": q["kind"],
            "named": q["changed"],
            "true": structural_changes(truth(ids[q["from"]]), truth(ids[q["to"]])),
            "verdict": q["verdict"],
            **_passage(q["passage"]),
        }
        for q in out["changes"]
    ]
    trends = {
        k: {x: t[x] for x in ("identified", "slope_per_K", "slope_std_per_K", "change_points")}
        for k, t in out["trends"].items()
    }
    return {"campaigns": campaigns, "pairs": pairs, "trends": trends}


def _passage(p: dict | None) -> dict:
    """A pair's passage evidence in short (empty without one)."""
    if p is None:
        return {}
    return {
        "passage_own": p["own"]["error_over_floor"],
        "passage_new": p["new"]["error_over_floor"],
        "passage_excess": p["excess_floors"],
        "passage_changed": p["changed"],
        "passage_band": p["band"],
        "passage_agrees": p["agrees"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=5, help="the series' first N (default 5)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    names = [c.name for c in series.SERIES[: args.campaigns]]
    work = Path(tempfile.mkdtemp())
    store = work / "store"
    w0 = time.perf_counter()
    steps = _steps(names, work, store)
    argv = ["monitor", series.STRUCTURE_ID, "--store", str(store), "--json"]
    _, modal_wall, _ = _run([*argv, "--no-passages"])
    text, wall, cpu = _run(argv)
    result = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "campaigns": names,
        "load_average_1min": os.getloadavg()[0],
        "monitor_s": wall,
        "monitor_cpu_s": cpu,
        "monitor_no_passages_s": modal_wall,
        **{f"{k}_s": sum(v) for k, v in steps.items()},
        "total_s": time.perf_counter() - w0,
    }
    result["ratio_monitor_to_update_beam"] = wall / result["update_beam_s"]
    result["found"] = _against_truth(json.loads(text))
    if args.json:
        print(json.dumps(result))
        return
    for k, v in result.items():
        if k != "found":
            print(f"{k}: {v}")
    for c in result["found"]["campaigns"]:
        print(f"  {c}")
    for p in result["found"]["pairs"]:
        print(f"  {p}")
    print(f"  trends: {result['found']['trends']}")


if __name__ == "__main__":
    main()
