"""An ingest commits last: a failure anywhere in writing (the MCAP encoder, a full disk) leaves
every table at its previous version and no ``runs`` row, and the next ingest completes."""

import errno
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ballast.cli import main
from storage.delta import Store
from storage.mcap_archive import read_archive
from storage.mcap_bulk import BulkWriter
from storage.raw import latest_ingest

TABLES = ("accel", "laser", "qa", "runs")


def snapshot(store_dir):
    store = Store(store_dir)
    return {t: (store.version(t), store.read(t).num_rows) for t in TABLES}


def _set_distance(campaign, row: int, text: str) -> None:
    csv = campaign / "laser" / "p2.csv"
    lines = csv.read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if "Epoch time" in ln) + 1 + row
    lines[at] = lines[at].rsplit(";", 1)[0] + ";" + text
    csv.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("fault", "exit_code"),
    [(RuntimeError("encoder bug"), 1), (OSError(errno.ENOSPC, "No space left on device"), 2)],
)
def test_a_failing_archive_writer_leaves_the_previous_version(
    tiny_campaign, tmp_path, monkeypatch, capsys, fault, exit_code
):
    store_dir = tmp_path / "store"
    assert main(["ingest", str(tiny_campaign), "--store", str(store_dir)]) == 0
    before = snapshot(store_dir)
    old_hash = latest_ingest(Store(store_dir), "tiny")["input_hash"]
    _set_distance(tiny_campaign, 100, "no target")
    real_finish = BulkWriter.finish

    def failing(self):
        raise fault

    monkeypatch.setenv("BALLAST_LOG_DIR", str(tmp_path / "logs"))
    monkeypatch.setattr(BulkWriter, "finish", failing)
    assert main(["ingest", str(tiny_campaign), "--store", str(store_dir)]) == exit_code
    assert "Traceback" not in capsys.readouterr().err
    assert snapshot(store_dir) == before
    assert latest_ingest(Store(store_dir), "tiny")["input_hash"] == old_hash
    assert not list(store_dir.rglob("*.tmp"))
    monkeypatch.setattr(BulkWriter, "finish", real_finish)
    assert main(["ingest", str(tiny_campaign), "--store", str(store_dir)]) == 0
    new = latest_ingest(Store(store_dir), "tiny")
    assert new["input_hash"] != old_hash
    archive = store_dir / "mcap" / "tiny" / f"{new['input_hash'][:16]}.mcap"
    assert "no_target" in set(read_archive(archive)["/laser/L2/p2.csv"]["status"])


def test_an_absurd_distance_is_out_of_range_and_archived(tiny_campaign, tmp_path, capsys):
    _set_distance(tiny_campaign, 7, "1e300")
    store_dir = tmp_path / "store"
    assert main(["ingest", str(tiny_campaign), "--store", str(store_dir)]) == 0
    h = latest_ingest(Store(store_dir), "tiny")["input_hash"]
    d = read_archive(store_dir / "mcap" / "tiny" / f"{h[:16]}.mcap")["/laser/L2/p2.csv"]
    assert d["status"][7] == "out_of_range" and np.isnan(d["value"][7])


def _ingest_cmd(campaign, store_dir) -> list[str]:
    return [sys.executable, "-m", "ballast", "ingest", str(campaign), "--store", str(store_dir)]


def _consistent(store_dir, campaign_id: str) -> None:
    """Every table readable; a ``runs`` row exists only for inputs whose tables and archive
    are all written (the run's commit is its last write)."""
    store = Store(store_dir)
    for t in TABLES:
        store.read(t)
    runs = [r for r in store.read("runs").to_pylist() if r["campaign"] == campaign_id]
    for r in runs:
        assert (store_dir / "mcap" / campaign_id / f"{r['input_hash'][:16]}.mcap").is_file()
    if runs:
        latest = max(runs, key=lambda r: r["created_at"])["input_hash"]
        for kind in ("accel", "laser"):
            have = set(store.read(kind)["input_hash"].to_pylist())
            assert latest in have or len(runs) > 1, (kind, latest, have)


@pytest.mark.slow
def test_sigkill_at_ten_points_of_an_ingest(tiny_campaign, tmp_path):
    start = time.perf_counter()
    ref = subprocess.run(_ingest_cmd(tiny_campaign, tmp_path / "ref"), capture_output=True)
    assert ref.returncode == 0, ref.stderr
    duration = time.perf_counter() - start
    expected = snapshot(tmp_path / "ref")
    for k in range(1, 11):
        store_dir = tmp_path / f"s{k}"
        proc = subprocess.Popen(
            _ingest_cmd(tiny_campaign, store_dir),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(duration * k / 11)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _consistent(store_dir, "tiny")
        done = subprocess.run(_ingest_cmd(tiny_campaign, store_dir), capture_output=True)
        assert done.returncode == 0, done.stderr
        _consistent(store_dir, "tiny")
        rows = {t: n for t, (_, n) in snapshot(store_dir).items()}
        assert rows == {t: n for t, (_, n) in expected.items()}  # no duplicates, nothing lost
        assert not list(store_dir.rglob("*.tmp"))
