"""The results store: tagged commits, idempotent merges on the natural key, several writers at
once, time travel by version and by time, maintenance that keeps history, analyst reads, and
the object-store configuration (offline: options and filesystem construction only)."""

import multiprocessing
import time
from datetime import UTC, datetime

import pyarrow as pa
import pyarrow.compute as pc
import pytest

from schemas.tables import KEYS, RESULTS
from storage.delta import Store, arrow_filesystem, storage_options_from_env
from storage.maintenance import maintain
from storage.query import duckdb_connection, sql, to_pandas, to_polars


def ledger_rows(campaign: str, passages: list[str], version: str = "v1", error: float = 0.1):
    now = datetime.now(UTC)
    return pa.Table.from_pylist(
        [
            {
                "run_id": "r",
                "campaign": campaign,
                "passage": p,
                "model_version": version,
                "input_hash": "h",
                "code_version": "0",
                "created_at": now,
                "model_name": "base",
                "parent": None,
                "error": error,
                "correlation": 0.99,
            }
            for p in passages
        ],
        schema=RESULTS["ledger"],
    )


def test_commits_carry_run_campaign_and_code_version(tmp_path):
    store = Store(tmp_path).tagged(run_id="run-1", flow_run_id="f-123", deployment=None)
    assert store.merge("ledger", ledger_rows("c1", ["P1", "P2"])) == 2
    create, commit = store.history("ledger")[::-1]
    assert create["operation"] == "CREATE TABLE" and commit["operation"] == "MERGE"
    assert commit["ballast.run_id"] == "run-1" and commit["ballast.flow_run_id"] == "f-123"
    assert commit["ballast.campaign"] == "c1" and commit["ballast.code_version"]
    assert "ballast.deployment" not in commit


def test_same_rows_again_commit_nothing_and_a_changed_row_replaces_its_key(tmp_path):
    store = Store(tmp_path)
    store.merge("ledger", ledger_rows("c1", ["P1", "P2"]))
    v = store.version("ledger")
    assert store.merge("ledger", ledger_rows("c1", ["P1", "P2"])) == 0
    assert store.version("ledger") == v
    assert store.merge("ledger", ledger_rows("c1", ["P2"], error=0.05)) == 1
    t = store.read("ledger").sort_by("passage")
    assert t["passage"].to_pylist() == ["P1", "P2"] and t["error"].to_pylist() == [0.1, 0.05]


def _writer(root: str, k: int, n_batches: int) -> None:
    store = Store(root).tagged(run_id=f"w{k}")
    for b in range(n_batches):
        # writers share half their keys: the same rows reach the table from two writers
        store.merge("ledger", ledger_rows("c", [f"P{k}-{b}", f"P{(k + 1) % 4}-{b}"]))


def test_concurrent_writers_land_every_row_once(tmp_path):
    root = str(tmp_path / "store")
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(root, k, 5)) for k in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    t = Store(root).read("ledger")
    keys = list(zip(*(t[k].to_pylist() for k in KEYS["ledger"]), strict=True))
    assert len(keys) == len(set(keys)) == 4 * 5  # every key once, none lost
    history = Store(root).history("ledger")
    writers = {h["ballast.run_id"] for h in history if h["operation"] == "MERGE"}
    assert len(writers) >= 2 and writers <= {"w0", "w1", "w2", "w3"}


def test_time_travel_by_version_and_by_time(tmp_path):
    store = Store(tmp_path)
    store.merge("ledger", ledger_rows("c1", ["P1"]))
    before = store.read("ledger")
    v0 = store.version("ledger")
    time.sleep(0.05)
    between = datetime.now(UTC)
    time.sleep(0.05)
    store.merge("ledger", ledger_rows("c1", ["P2", "P3"]))
    assert store.read("ledger").num_rows == 3
    assert store.read("ledger", version=v0).equals(before)
    assert store.read("ledger", as_of=between).equals(before)
    assert store.read("ledger", as_of=between.isoformat()).equals(before)
    assert store.read("ledger", as_of=datetime(2020, 1, 1, tzinfo=UTC)).num_rows == 0


def test_maintenance_compacts_checkpoints_and_keeps_history(tmp_path):
    store = Store(tmp_path).tagged(run_id="maint")
    for k in range(6):
        store.merge("ledger", ledger_rows("c1", [f"P{k}"]))
    old = store.read("ledger", version=2)
    rows = store.read("ledger").sort_by("passage")
    (m,) = maintain(store, ["ledger"])
    assert m.files_before == 6 and m.files_after == 1
    assert m.version_after == m.version_before + 1 and m.vacuumed == []
    assert store.read("ledger").sort_by("passage").equals(rows)
    assert store.read("ledger", version=2).equals(old)  # within the retention: still readable
    assert list((tmp_path / "results" / "ledger" / "_delta_log").glob("*.checkpoint.parquet"))
    assert store.history("ledger")[0]["ballast.run_id"] == "maint"
    with pytest.raises(Exception, match="retention"):
        maintain(store, ["ledger"], retention_hours=0)  # would end time travel: refused
    with pytest.raises(KeyError, match="nope"):
        maintain(store, ["nope"])


def test_analysts_query_results_with_duckdb_pandas_and_polars(tmp_path):
    store = Store(tmp_path)
    store.merge("ledger", ledger_rows("c1", ["P1", "P2"]))
    v0 = store.version("ledger")
    store.merge("ledger", ledger_rows("c2", ["P1"], error=0.3))
    q = "select campaign, count(*) n, max(error) e from ledger group by 1 order by 1"
    assert sql(store, q).to_pylist() == [
        {"campaign": "c1", "n": 2, "e": 0.1},
        {"campaign": "c2", "n": 1, "e": 0.3},
    ]
    con = duckdb_connection(store, version=v0, tables=["ledger"])
    assert con.sql("select count(*) from ledger").fetchall() == [(2,)]
    df = to_pandas(store, "ledger", filters=pc.field("campaign") == "c2")
    assert list(df["error"]) == [0.3]
    try:
        import polars  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install polars"):
            to_polars(store, "ledger")
    else:
        assert to_polars(store, "ledger").height == 3


def test_s3_store_configuration_offline():
    env = {
        "AWS_ENDPOINT_URL": "http://minio:9000",
        "AWS_ACCESS_KEY_ID": "ballast",
        "AWS_SECRET_ACCESS_KEY": "secret-from-env",
    }
    opts = storage_options_from_env(env)
    assert opts == {
        **env,
        "AWS_REGION": "us-east-1",
        "AWS_ALLOW_HTTP": "true",
        "conditional_put": "etag",
    }
    store = Store("s3://ballast/store/", storage_options=opts)
    assert store.remote and store.uri("ledger") == "s3://ballast/store/results/ledger"
    assert store.uri("laser") == "s3://ballast/store/raw/laser"
    fs = arrow_filesystem(opts)
    assert fs.type_name == "s3"
    assert "AWS_ALLOW_HTTP" not in storage_options_from_env(
        {"AWS_ENDPOINT_URL": "https://s3.example.org"}
    )
