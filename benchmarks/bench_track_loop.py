"""Benchmark: the diagnosis loop on one case of the track reference set (tests/track_reference),
as docs/diagnosis.md's table gives it: per round the verdict, the error over the noise floor
and the diagnosis's seconds; the fitted values beside the truth; the loop's seconds; and each
fitted parameter held at its true value (:func:`tests.support.reference_cases.held_at_truth`),
the held calibrations' errors over the free one's.

The case is read through a store as a user's campaign (:func:`tests.support.track_cases.open_case`)
and the loop runs from the tutorial's base model (:func:`tests.support.track_cases.run_loop`), the
time-stepping candidates off unless ``--time-varying``.

Run by hand: ``python benchmarks/bench_track_loop.py CASE [--time-varying] [--workers N] [--json]``
(tens of minutes per case on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import pipeline.diagnosis.loop as loop
from tests.support.reference_cases import held_at_truth
from tests.support.track_cases import open_case, run_loop, summary


def _timed_diagnoses(seconds: list[float]) -> None:
    """Record each diagnosis's wall time in ``seconds`` (the loop calls ``loop.diagnose``)."""
    inner = loop.diagnose

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            seconds.append(time.perf_counter() - t0)

    loop.diagnose = timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", help="a case of tests/track_reference/data (e.g. bearings_2e9)")
    ap.add_argument("--time-varying", action="store_true", help="scan the time-stepping effects")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    diagnoses: list[float] = []
    _timed_diagnoses(diagnoses)
    with tempfile.TemporaryDirectory() as tmp:
        tc = open_case(args.case, Path(tmp) / "store")
        rounds, seconds = run_loop(
            tc, Path(tmp), time_varying=args.time_varying, workers=args.workers
        )
    out = summary(tc, rounds, seconds)
    final = rounds[-1].calibration
    held = held_at_truth(rounds[-1].model, tc, final)
    out["diagnosis_seconds"] = diagnoses
    out["held_over_free"] = {k: e / final.error for k, e in held.items()}
    out["machine"] = f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"
    out["load_average"] = os.getloadavg()
    print(json.dumps(out, default=str) if args.json else _text(out))


def _text(out: dict) -> str:
    lines = [f"{out['case']}: hidden {', '.join(out['hidden'])}"]
    for v, r, s in zip(out["verdicts"], out["ratios"], out["diagnosis_seconds"], strict=True):
        lines.append(f"  {r:8.3f} x floor -> {v}  ({s:.0f} s)")
    for k, v in out["fitted"].items():
        truth = f" (truth {out['truth'][k]:.6g})" if k in out["truth"] else ""
        lines.append(f"  {k} = {v:.6g}{truth}")
    held = ", ".join(f"{k} {x:.5f}" for k, x in out["held_over_free"].items())
    lines += [f"  held at truth / free: {held}", f"  loop {out['seconds']:.0f} s; {out['machine']}"]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
