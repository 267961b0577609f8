"""A calibration killed at any point leaves the store consistent, and a re-run completes it.

``ballast calibrate`` writes, per passage, its figure (to a temporary name, then renamed), its
``calibrations`` row, then its ``ledger`` row (stages/jobs.py::write_calibration). Consistent
means: every table reads; every ledger row has the calibration it summarises; no figure is
half-written. A re-run writes what is missing and nothing twice (its fits are seeded, so a
passage already written merges as unchanged).
"""

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from storage.delta import Store

MODEL = 'name = "base+damping"\n[base]\nEI_Nm2 = { fit = true }\n[effects.bridge_damping]\n'
RESULTS = ("calibrations", "ledger")


def _ballast(*args) -> list[str]:
    return [sys.executable, "-m", "ballast", *map(str, args)]


def _calibrate(store_dir: Path, model: Path) -> list[str]:
    return _ballast("calibrate", "tiny", "--all", "--model", model, "--store", store_dir)


def _rows(store_dir: Path, table: str) -> list[dict]:
    store = Store(store_dir)
    return store.read(table).to_pylist() if store.version(table) is not None else []


def _complete_png(path: Path) -> bool:
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:-4] == b"IEND"


def _consistent(store_dir: Path) -> None:
    calibrations = {
        (r["campaign"], r["passage"], r["model_version"]): r["error"]
        for r in _rows(store_dir, "calibrations")
    }
    for r in _rows(store_dir, "ledger"):
        key = (r["campaign"], r["passage"], r["model_version"])
        assert calibrations.get(key) == r["error"], f"ledger row without its calibration: {key}"
    for png in (store_dir / "figures").rglob("*.png"):
        if not png.name.startswith("."):
            assert _complete_png(png), f"half-written figure {png}"


@pytest.fixture
def ingested(tiny_campaign, tmp_path) -> tuple[Path, Path]:
    """The tiny campaign, given an EI so it calibrates without modes, ingested; (store, model)."""
    manifest = tiny_campaign / "campaign.toml"
    text = manifest.read_text()
    manifest.write_text(text.replace("[bridge]\n", "[bridge]\nEI_Nm2 = 4.5e10\n", 1))
    store_dir = tmp_path / "ingested"
    done = subprocess.run(
        _ballast("ingest", tiny_campaign, "--store", store_dir), capture_output=True
    )
    assert done.returncode == 0, done.stderr
    model = tmp_path / "damping.toml"
    model.write_text(MODEL)
    return store_dir, model


@pytest.mark.slow
def test_sigkill_at_ten_points_of_a_calibration(ingested, tmp_path):
    base, model = ingested
    ref_dir = tmp_path / "ref"
    shutil.copytree(base, ref_dir, symlinks=True)
    start = time.perf_counter()
    ref = subprocess.run(_calibrate(ref_dir, model), capture_output=True)
    assert ref.returncode == 0, ref.stderr
    duration = time.perf_counter() - start
    expected = {t: len(_rows(ref_dir, t)) for t in RESULTS}
    assert expected == {"calibrations": 2, "ledger": 2}
    for k in range(1, 11):
        store_dir = tmp_path / f"s{k}"
        shutil.copytree(base, store_dir, symlinks=True)
        proc = subprocess.Popen(
            _calibrate(store_dir, model), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        time.sleep(duration * k / 11)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _consistent(store_dir)
        done = subprocess.run(_calibrate(store_dir, model), capture_output=True)
        assert done.returncode == 0, done.stderr
        _consistent(store_dir)
        assert {t: len(_rows(store_dir, t)) for t in RESULTS} == expected  # nothing twice
        figures = sorted((store_dir / "figures").rglob("*"))
        assert [p.name for p in figures if p.is_file() and p.name.startswith(".")] == []
        assert len([p for p in figures if p.suffix == ".png"]) == 2
