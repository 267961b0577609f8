"""Issue 25: a store damaged outside ballast is named on ``ballast ingest`` too (the issue's
deleted Parquet file was reported as a write error): exit 2 naming the table and the file,
before any commit, every table at its previous version."""

from __future__ import annotations

from storage.delta import Store
from tests.support.cli import run_ballast

TABLES = ("accel", "laser", "qa", "runs")


def _edited(folder) -> None:
    """A new input hash: the manifest's structure renamed."""
    toml = folder / "campaign.toml"
    toml.write_text(toml.read_text().replace('structure = "test"', 'structure = "t2"'))


def _ingest(folder, store_dir):
    return run_ballast("ingest", str(folder), "--store", str(store_dir))


def _assert_named(r, *named: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert "write" not in r.stderr.split("damaged")[0], r.stderr
    for text in named:
        assert text in r.stderr, (text, r.stderr)


def test_ingest_over_a_deleted_parquet_file_names_table_and_file(tiny_campaign, tmp_path):
    store_dir = tmp_path / "s"
    assert _ingest(tiny_campaign, store_dir).returncode == 0
    part = next((store_dir / "raw" / "accel").rglob("*.parquet"))
    part.unlink()
    before = {t: Store(store_dir).version(t) for t in TABLES}
    _edited(tiny_campaign)
    r = _ingest(tiny_campaign, store_dir)
    _assert_named(r, "table accel is damaged", "a file its log lists is missing", str(part))
    assert {t: Store(store_dir).version(t) for t in TABLES} == before


def test_oma_over_a_truncated_log_json_names_the_file(tiny_campaign, tmp_path):
    store_dir = tmp_path / "s"
    assert _ingest(tiny_campaign, store_dir).returncode == 0
    log = sorted((store_dir / "raw" / "accel" / "_delta_log").glob("*.json"))[-1]
    log.write_text(log.read_text()[:300])
    before = {t: Store(store_dir).version(t) for t in ("laser", "qa", "runs")}
    r = run_ballast("oma", "tiny", "--store", str(store_dir))
    _assert_named(r, "table accel is damaged", str(log), "not valid JSON")
    assert {t: Store(store_dir).version(t) for t in ("laser", "qa", "runs")} == before
