"""The demo run the demo, report and queries tests share: a smaller demo (the unknown-weight
passage P2 only, a small Sobol study, a coarse velocity study; the full twenty minutes of
ambient record, which the close bending and torsion modes at 8.6 and 9 Hz need) run once per
test session through the command line."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.support.once import built_once

SMALL = ("--passages", "P2", "--sobol-n", "8", "--velocity-step", "40")


@dataclass
class DemoRun:
    out: Path
    summary: dict
    truth: dict
    seconds: float

    @property
    def store(self) -> Path:
        return self.out / "store"

    @property
    def report(self) -> Path:
        return Path(self.summary["report"])


def run_demo(out: Path, *args: str, timeout: float = 900) -> DemoRun:
    """``ballast demo --out OUT --json ARGS`` in a subprocess (worktree code on PYTHONPATH)."""
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "ballast", "demo", "--out", str(out), "--json", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    seconds = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads(r.stdout)
    truth = json.loads((out / "truth.json").read_text())
    return DemoRun(out, summary, truth, seconds)


def _load(out: Path) -> DemoRun:
    summary = json.loads((out.parent / "summary.json").read_text())
    truth = json.loads((out / "truth.json").read_text())
    return DemoRun(out, summary, truth, float((out.parent / "seconds.txt").read_text()))


def _build_small(folder: Path) -> None:
    run = run_demo(folder / "out", *SMALL)
    (folder / "summary.json").write_text(json.dumps(run.summary))
    (folder / "seconds.txt").write_text(repr(run.seconds))


@pytest.fixture(scope="session")
def small_demo(tmp_path_factory) -> DemoRun:
    """The smaller demo, run once per test session (shared by the xdist workers)."""
    return _load(built_once(tmp_path_factory, "small-demo", _build_small) / "out")
