"""An ingest commits last: a failure anywhere in writing (the MCAP encoder, a full disk) leaves
every table at its previous version and no ``runs`` row, and the next ingest completes."""

import errno
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ballast.cli import main
from pipeline.ingest.campaign import read_campaign
from storage.delta import Store
from storage.mcap_archive import read_archive
from storage.mcap_bulk import BulkWriter
from storage.raw import latest_ingest, read_stream, write_campaign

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


def test_a_crash_before_the_runs_row_leaves_the_previous_ingest_whole(
    tiny_campaign, tmp_path, monkeypatch
):
    store = Store(tmp_path / "store")
    write_campaign(store, read_campaign(tiny_campaign))
    old_hash = latest_ingest(store, "tiny")["input_hash"]
    old = read_stream(store, "laser", "tiny", "L2")
    _set_distance(tiny_campaign, 100, "no target")
    changed = read_campaign(tiny_campaign)
    real_merge = Store.merge

    def crash_at_runs(self, table, rows):
        if table == "runs":
            raise KeyboardInterrupt  # the process dies here
        return real_merge(self, table, rows)

    monkeypatch.setattr(Store, "merge", crash_at_runs)
    with pytest.raises(KeyboardInterrupt):
        write_campaign(store, changed)
    monkeypatch.setattr(Store, "merge", real_merge)
    assert latest_ingest(store, "tiny")["input_hash"] == old_hash
    after = read_stream(store, "laser", "tiny", "L2")  # the committed ingest's samples only
    assert all(np.array_equal(after[k], old[k]) for k in ("t_ns", "raw", "status"))
    write_campaign(store, changed)
    assert latest_ingest(store, "tiny")["input_hash"] == changed.input_hash
    assert store.read("laser").num_rows == 2 * (3000 + 2500)  # the staged rows once, old pruned
    assert "no_target" in set(read_stream(store, "laser", "tiny", "L2")["status"])


def test_returning_to_earlier_inputs_is_a_new_ingest(tiny_campaign, tmp_path):
    store = Store(tmp_path / "store")
    first = read_campaign(tiny_campaign)
    write_campaign(store, first)
    _set_distance(tiny_campaign, 100, "no target")
    write_campaign(store, read_campaign(tiny_campaign))
    assert write_campaign(store, first).written["runs"] == 1
    assert latest_ingest(store, "tiny")["input_hash"] == first.input_hash
    assert "no_target" not in set(read_stream(store, "laser", "tiny", "L2")["status"])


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
            assert latest in have, (kind, latest, have)  # the committed ingest stays whole


@pytest.mark.slow
def test_sigkill_at_ten_points_of_an_ingest(tiny_campaign, tmp_path):
    """Each kill lands in a store that already holds the campaign's earlier inputs, so the
    window between the new samples and the ``runs`` row is exercised (even points: a store
    with an earlier ingest; odd points: an empty store)."""
    earlier = tmp_path / "earlier"
    assert subprocess.run(_ingest_cmd(tiny_campaign, earlier), capture_output=True).returncode == 0
    _set_distance(tiny_campaign, 100, "no target")
    shutil.copytree(earlier, tmp_path / "ref", symlinks=True)
    start = time.perf_counter()
    ref = subprocess.run(_ingest_cmd(tiny_campaign, tmp_path / "ref"), capture_output=True)
    assert ref.returncode == 0, ref.stderr
    duration = time.perf_counter() - start
    fresh = subprocess.run(_ingest_cmd(tiny_campaign, tmp_path / "fresh"), capture_output=True)
    assert fresh.returncode == 0, fresh.stderr
    expected = {
        start: {t: n for t, (_, n) in snapshot(tmp_path / start).items()}
        for start in ("ref", "fresh")
    }
    for k in range(1, 11):
        store_dir = tmp_path / f"s{k}"
        if k % 2 == 0:
            shutil.copytree(earlier, store_dir, symlinks=True)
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
        assert rows == expected["ref" if k % 2 == 0 else "fresh"]  # no duplicates, none lost
        assert not list(store_dir.rglob("*.tmp"))
