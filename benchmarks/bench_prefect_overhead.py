"""Benchmark: the overhead of one Prefect task, and the chunk size of parameter sweeps.

Times N trivial tasks submitted from a flow (thread pool task runner, a real temporary Prefect
server) against the same work in a plain loop, for the overhead per task; then one model run
of a sweep (the truncated model of a short passage, as a Sobol study runs it) and the chunk
size at which the overhead stays below 5 % of a chunk's work.

Run by hand: ``python benchmarks/bench_prefect_overhead.py [--n 300] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def _work(x: float) -> float:
    return x * 2.0


def overhead_per_task(n: int, repeats: int = 3) -> dict:
    """Seconds of Prefect per task: (flow of n tasks - plain loop) / n, median of repeats."""
    from prefect import flow, task
    from prefect.cache_policies import NO_CACHE

    trivial = task(_work, name="trivial", cache_policy=NO_CACHE)

    @flow(name="overhead")
    def many(n: int) -> float:
        futures = [trivial.submit(float(i)) for i in range(n)]
        return sum(f.result() for f in futures)

    @flow(name="overhead-sequential")
    def sequential(n: int) -> float:
        return sum(trivial(float(i)) for i in range(n))

    many(5)  # warm up: the server, the flow, the task
    out = {}
    for name, fn in (("submitted", many), ("called", sequential)):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn(n)
            t_flow = time.perf_counter() - t0
            t0 = time.perf_counter()
            sum(_work(float(i)) for i in range(n))
            t_plain = time.perf_counter() - t0
            times.append((t_flow - t_plain) / n)
        out[name] = statistics.median(times)
    return out


def model_run_seconds(repeats: int = 20) -> float:
    """One run of a sweep: the truncated base model with damping on a 6 s, 1 kHz record."""
    from pipeline.physics.model import FAST, BridgeCase, Model
    from pipeline.physics.paper import TRACK
    from pipeline.physics.trains import Train
    from pipeline.synth.campaign import TRAIN_TABLES

    train = Train.from_manifest("regional-2L7C", TRAIN_TABLES["regional-2L7C"])
    case = BridgeCase(19.85, 28015.0, 1.3068e11, train, 200 / 3.6, (19.85 / 2,), TRACK)
    model = Model(case, ["bridge_damping"]).with_truncation(FAST)
    t = np.arange(6000) / 1000.0
    model.simulate(t, {"base.t_entry_s": 1.0})
    t0 = time.perf_counter()
    for k in range(repeats):
        model.simulate(t, {"base.t_entry_s": 1.0, "bridge_damping.zeta": 0.01 + 0.001 * k})
    return (time.perf_counter() - t0) / repeats


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=300, help="tasks per flow run")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness():
        over = overhead_per_task(args.n)
    run = model_run_seconds()
    # the sweep submits its chunks, so the submitted overhead is the one that counts
    chunk = int(np.ceil(over["submitted"] / (0.05 * run)))
    out = {
        "tasks": args.n,
        "overhead_s_per_task": over,
        "model_run_s": run,
        "chunk_for_5pct": chunk,
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"Prefect overhead per task ({args.n} trivial tasks, median of 3):")
    for k, v in over.items():
        print(f"  {k:<10} {1e3 * v:7.2f} ms")
    print(f"one sweep model run: {1e3 * run:.1f} ms")
    print(f"chunk size for overhead < 5 % of the work: {chunk} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
