"""The versioned results store: Delta Lake tables with provenance, merged on natural keys.

Every write is one atomic Delta commit (data files first, then the log entry), so a crash
leaves the previous version readable and no half-written rows visible; a write whose rows are
already there (same natural key, same content) commits nothing, so re-runs are idempotent.
Old versions stay readable (``read(table, version=...)``).
"""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as pads
from deltalake import DeltaTable, write_deltalake
from deltalake.exceptions import TableNotFoundError

from schemas.tables import KEYS, RESULTS, SAMPLES

TABLES = {**RESULTS, "accel": SAMPLES, "laser": SAMPLES}


def _row_key(row: dict, columns: list[str]) -> tuple:
    """A row's content as a hashable tuple in which NaN equals NaN."""
    return tuple("NaN" if isinstance(v, float) and v != v else v for v in (row[c] for c in columns))


def default_root() -> Path:
    """``$BALLAST_STORE`` or ``./ballast-store``."""
    return Path(os.environ.get("BALLAST_STORE", "ballast-store"))


class Store:
    """A folder of Delta tables: ``raw/accel``, ``raw/laser`` and ``results/<table>``.

    Parameters
    ----------
    root : path
        The store's folder (created on first write).
    """

    def __init__(self, root: str | Path | None = None) -> None:
        self.root = Path(root) if root is not None else default_root()

    def uri(self, table: str) -> str:
        """The folder of a table."""
        if table not in TABLES:
            raise KeyError(f"unknown table {table!r}; tables: {sorted(TABLES)}")
        sub = "raw" if table in ("accel", "laser") else "results"
        return str(self.root / sub / table)

    def table(self, table: str, version: int | None = None) -> DeltaTable | None:
        """The Delta table (at a version), or None before its first write."""
        try:
            return DeltaTable(self.uri(table), version=version)
        except TableNotFoundError:
            return None

    def dataset(self, table: str, version: int | None = None) -> pads.Dataset:
        """A table (at a version) as a pyarrow dataset over its active Parquet files.

        Read through pyarrow rather than ``DeltaTable.to_pyarrow_dataset``: after a merge in the
        same process, the latter makes the interpreter abort at exit (delta-rs issue 2184).
        DuckDB, pandas and polars read this dataset directly.
        """
        dt = self.table(table, version)
        schema = TABLES[table]
        if dt is None:
            return pads.dataset(schema.empty_table())
        files = [u.removeprefix("file://") for u in dt.file_uris()]
        if not files:
            return pads.dataset(schema.empty_table())
        part = dt.metadata().partition_columns
        return pads.dataset(
            files,
            schema=schema,
            format="parquet",
            partitioning=pads.partitioning(
                pa.schema([schema.field(c) for c in part]), flavor="hive"
            )
            if part
            else None,
            partition_base_dir=self.uri(table) if part else None,
        )

    def read(self, table: str, version: int | None = None, filters=None) -> pa.Table:
        """A table as Arrow (empty with its schema before the first write)."""
        return self.dataset(table, version).to_table(filter=filters)

    def version(self, table: str) -> int | None:
        """The table's current version, None before the first write."""
        dt = self.table(table)
        return None if dt is None else dt.version()

    def replace_campaign(self, table: str, campaign: str, data: pa.Table) -> bool:
        """Replace one campaign's partition of a sample table in one commit.

        Returns False (and commits nothing) when the partition already holds exactly these
        inputs (same ``input_hash``).
        """
        data = data.cast(TABLES[table])
        dt = self.table(table)
        new_hash = set(pc.unique(data["input_hash"]).to_pylist())
        if dt is not None:
            have = self.dataset(table).to_table(
                columns=["input_hash"], filter=pc.field("campaign") == campaign
            )
            if have.num_rows and set(pc.unique(have["input_hash"]).to_pylist()) == new_hash:
                return False
        Path(self.uri(table)).parent.mkdir(parents=True, exist_ok=True)
        write_deltalake(
            self.uri(table),
            data,
            mode="overwrite",
            partition_by=["campaign"],
            predicate=f"campaign = '{campaign}'" if dt is not None else None,
        )
        return True

    def delete_campaign(self, table: str, campaign: str) -> bool:
        """Remove a campaign's rows in one commit; False (nothing committed) if it had none."""
        dt = self.table(table)
        if (
            dt is None
            or not self.dataset(table)
            .to_table(columns=["campaign"], filter=pc.field("campaign") == campaign)
            .num_rows
        ):
            return False
        dt.delete(predicate=f"campaign = '{campaign}'")
        return True

    def merge(self, table: str, rows: pa.Table) -> int:
        """Insert rows whose natural key is new, update those whose content changed.

        Returns the number of rows written (0: nothing committed).
        """
        schema = TABLES[table]
        rows = rows.select(schema.names).cast(schema)
        keys = KEYS[table]
        dt = self.table(table)
        if dt is None:
            Path(self.uri(table)).parent.mkdir(parents=True, exist_ok=True)
            write_deltalake(self.uri(table), rows, mode="error")
            return rows.num_rows
        existing = self.dataset(table).to_table()
        content = [n for n in schema.names if n not in ("run_id", "created_at")]
        if existing.num_rows:
            old = {_row_key(r, content) for r in existing.select(content).to_pylist()}
            fresh = [
                i
                for i, r in enumerate(rows.select(content).to_pylist())
                if _row_key(r, content) not in old
            ]
            if not fresh:
                return 0
            rows = rows.take(fresh)
        predicate = " AND ".join(
            f"(t.`{k}` = s.`{k}` OR (t.`{k}` IS NULL AND s.`{k}` IS NULL))" for k in keys
        )
        (
            dt.merge(rows, predicate=predicate, source_alias="s", target_alias="t")
            .when_matched_update_all()
            .when_not_matched_insert_all()
            .execute()
        )
        return rows.num_rows

    def history(self, table: str) -> list[dict]:
        """Commits of a table, newest first."""
        dt = self.table(table)
        return [] if dt is None else dt.history()
