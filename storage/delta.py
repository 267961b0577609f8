"""The versioned results store: Delta Lake tables with provenance, merged on natural keys.

Every write is one atomic Delta commit (data files first, then the log entry), so a crash
leaves the previous version readable and no half-written rows visible; a write whose rows are
already there (same natural key, same content) commits nothing, so re-runs are idempotent.
Every commit is tagged (commit info ``ballast.*``: run id, flow run id, campaign, code
version). Several writers may work on one table at once: Delta's optimistic concurrency makes a
conflicting commit fail, and the write is recomputed against the new version and retried. Old
versions stay readable by number or by time (``read(table, version=...)`` or ``as_of=...``).

The root is a local folder by default, or ``s3://bucket/prefix`` (MinIO in the compose stack)
with the object-store options taken from the environment (:func:`storage_options_from_env`).
"""

from __future__ import annotations

import os
import random
import time
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as pads
from deltalake import CommitProperties, DeltaTable, write_deltalake
from deltalake.exceptions import CommitFailedError, DeltaError, TableNotFoundError

from schemas.tables import KEYS, RESULTS, SAMPLES

TABLES = {**RESULTS, "accel": SAMPLES, "laser": SAMPLES}
TAG_PREFIX = "ballast."
COMMIT_ATTEMPTS = 12
#: a new table's ``delta.checkpointInterval``: each load of a table replays at most this many
#: commit files after its latest checkpoint (Delta's default, 100, made every ingest of a
#: store under scheduled runs read more of the log than the one before)
CHECKPOINT_EVERY = 10
#: a results table is compacted by the merge that leaves it with more files than this: each
#: merge adds a small file and every read opens them all, so a ``runs`` table under scheduled
#: runs made every ingest slower than the one before (``storage/maintenance.py`` still compacts
#: the sample tables and vacuums on its schedule)
COMPACT_AT = 8


def code_version() -> str:
    """The installed ballast version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ballast")
    except PackageNotFoundError:
        return "0+unknown"


def _row_key(row: dict, columns: list[str]) -> tuple:
    """A row's content as a hashable tuple in which NaN equals NaN."""
    return tuple("NaN" if isinstance(v, float) and v != v else v for v in (row[c] for c in columns))


def default_root() -> str:
    """``$BALLAST_STORE`` or ``./ballast-store``."""
    return os.environ.get("BALLAST_STORE", "ballast-store")


def is_remote(root: str) -> bool:
    """Whether a store root is an object-store URI (``s3://...``) rather than a folder."""
    return "://" in root and not root.startswith("file://")


def storage_options_from_env(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """Object-store options for an ``s3://`` root, from the standard AWS variables.

    ``AWS_ENDPOINT_URL`` (MinIO: ``http://minio:9000``), ``AWS_ACCESS_KEY_ID``,
    ``AWS_SECRET_ACCESS_KEY``, ``AWS_REGION`` (default ``us-east-1``). An ``http://`` endpoint
    allows plain HTTP. Concurrent writers need an atomic put-if-absent for the log: MinIO and
    S3 have conditional writes, which ``conditional_put = etag`` selects (override with
    ``BALLAST_S3_CONDITIONAL_PUT``).
    """
    env = os.environ if env is None else env
    opts = {
        k: env[k]
        for k in ("AWS_ENDPOINT_URL", "AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY")
        if env.get(k)
    }
    opts["AWS_REGION"] = env.get("AWS_REGION", "us-east-1")
    if opts.get("AWS_ENDPOINT_URL", "").startswith("http://"):
        opts["AWS_ALLOW_HTTP"] = "true"
    opts["conditional_put"] = env.get("BALLAST_S3_CONDITIONAL_PUT", "etag")
    return opts


def arrow_filesystem(storage_options: Mapping[str, str]):
    """The pyarrow filesystem that reads the Parquet files of an ``s3://`` store."""
    from pyarrow import fs

    endpoint = storage_options.get("AWS_ENDPOINT_URL", "")
    scheme = "http" if endpoint.startswith("http://") else "https"
    return fs.S3FileSystem(
        access_key=storage_options.get("AWS_ACCESS_KEY_ID"),
        secret_key=storage_options.get("AWS_SECRET_ACCESS_KEY"),
        region=storage_options.get("AWS_REGION", "us-east-1"),
        endpoint_override=endpoint.split("://", 1)[-1] or None,
        scheme=scheme,
    )


class StoreDamaged(Exception):
    """A table's files were damaged or deleted outside ballast: a log entry that is not
    valid JSON, a data file the log lists that is gone or unreadable, or one without a
    column of the table's schema. The message names the table and the file."""


def _bad_log_file(log_dir: Path) -> str | None:
    """The first commit file of a local ``_delta_log`` that is not valid JSON lines."""
    import json

    for path in sorted(log_dir.glob("*.json")):
        try:
            for line in path.read_text().splitlines():
                if line.strip():
                    json.loads(line)
        except (ValueError, OSError) as exc:
            return f"{path} ({exc})"
    return None


def _is_conflict(exc: Exception) -> bool:
    """A commit lost a race (another writer committed first), or a first write found the table
    created meanwhile: recompute against the new version and commit again."""
    if isinstance(exc, CommitFailedError):
        return True
    text = str(exc).lower()
    return isinstance(exc, DeltaError) and any(
        s in text for s in ("conflict", "concurrent", "already exists", "version already")
    )


class Store:
    """A set of Delta tables: ``raw/accel``, ``raw/laser`` and ``results/<table>``.

    Parameters
    ----------
    root : path or str
        The store's folder (created on first write) or an ``s3://bucket/prefix`` URI.
    tags : mapping, optional
        Written into every commit's info as ``ballast.<key>`` (``run_id``, ``flow_run_id``,
        ...); ``code_version`` is always added, ``campaign`` from the rows when they hold one.
    storage_options : mapping, optional
        Object-store options of an ``s3://`` root (default: :func:`storage_options_from_env`).

    Attributes
    ----------
    files_root : Path
        Where figures and the MCAP archive go: the root itself for a folder store,
        ``$BALLAST_FILES`` (default ``./ballast-files``) for an object store.
    """

    def __init__(
        self,
        root: str | Path | None = None,
        *,
        tags: Mapping[str, str] | None = None,
        storage_options: Mapping[str, str] | None = None,
    ) -> None:
        raw = str(root) if root is not None else default_root()
        self.remote = is_remote(raw)
        self.root: Path | str = raw.rstrip("/") if self.remote else Path(raw)
        self.tags = dict(tags or {})
        files = os.environ.get("BALLAST_FILES", "ballast-files")
        self.files_root = Path(files) if self.remote else Path(raw)
        if self.remote:
            opts = storage_options_from_env() if storage_options is None else storage_options
            self.storage_options: dict[str, str] | None = dict(opts)
        else:
            self.storage_options = None

    @property
    def location(self) -> str:
        """Where the store is, as results and cache keys name it: the ``s3://`` URI, or the
        folder's absolute path."""
        return str(self.root) if self.remote else str(Path(self.root).resolve())

    def tagged(self, **tags: str | None) -> Store:
        """The same store with more commit tags (None values dropped)."""
        new = {**self.tags, **{k: str(v) for k, v in tags.items() if v is not None}}
        return Store(self.root, tags=new, storage_options=self.storage_options)

    def uri(self, table: str) -> str:
        """The location of a table."""
        if table not in TABLES:
            raise KeyError(f"unknown table {table!r}; tables: {sorted(TABLES)}")
        sub = "raw" if table in ("accel", "laser") else "results"
        if self.remote:
            return f"{self.root}/{sub}/{table}"
        return str(self.root / sub / table)

    def commit_properties(self, campaign: str | None = None) -> CommitProperties:
        """The commit info of a write: the store's tags, the code version, the campaign."""
        meta = {f"{TAG_PREFIX}{k}": v for k, v in self.tags.items()}
        meta[f"{TAG_PREFIX}code_version"] = code_version()
        if campaign is not None:
            meta[f"{TAG_PREFIX}campaign"] = campaign
        return CommitProperties(custom_metadata=meta)

    def _create(self, table: str) -> DeltaTable:
        """The table, created empty first if needed.

        Rows always reach a table through a merge or a predicate overwrite, never through the
        table's first write: a blind first write that loses the race with another writer's is
        rebased by delta-rs into an append, duplicating rows; creating an empty table is a
        commit of version 0 that only one writer can make.
        """
        dt = self.table(table)
        if dt is not None:
            return dt
        if not self.remote:
            Path(self.uri(table)).parent.mkdir(parents=True, exist_ok=True)
        try:
            DeltaTable.create(
                self.uri(table),
                TABLES[table],
                mode="ignore",
                partition_by=["campaign"] if table in ("accel", "laser") else None,
                configuration={"delta.checkpointInterval": str(CHECKPOINT_EVERY)},
                storage_options=self.storage_options,
                commit_properties=self.commit_properties(),
            )
        except DeltaError as exc:
            if not _is_conflict(exc):
                raise
        dt = self.table(table)
        if dt is None:
            raise RuntimeError(f"table {table} could not be created at {self.uri(table)}")
        return dt

    def table(
        self, table: str, version: int | None = None, as_of: datetime | str | None = None
    ) -> DeltaTable | None:
        """The Delta table (at a version number or the version current at a time), or None
        before its first write (or before the time asked for)."""
        try:
            dt = DeltaTable(self.uri(table), version=version, storage_options=self.storage_options)
        except TableNotFoundError:
            return None
        except DeltaError as exc:
            self._raise_if_damaged_log(table, exc)
            raise
        if as_of is not None:
            try:
                dt.load_as_version(as_of)
            except DeltaError:
                if _first_commit_ms(dt) > _ms(as_of):
                    return None
                raise
        return dt

    def _raise_if_damaged_log(self, table: str, exc: Exception) -> None:
        """Raise :class:`StoreDamaged` naming the log file when a table's log cannot be read
        because a commit file is not JSON (truncated, overwritten)."""
        if self.remote:
            if "json" not in str(exc).lower():
                return
            bad = f"a commit file under {self.uri(table)}/_delta_log"
        else:
            bad = _bad_log_file(Path(self.uri(table)) / "_delta_log")
            if bad is None:
                return
        raise StoreDamaged(
            f"store {self.location}: table {table} is damaged: {bad} is not valid JSON "
            "(truncated or overwritten outside ballast); restore it from a backup or copy "
            "the store again"
        ) from None

    def _checked(self, table: str, make) -> pads.Dataset:
        """The dataset over a version's files, each there, readable and with every column
        of the table (a file rewritten without one would read as nulls).

        Raises
        ------
        StoreDamaged
            Naming the table and the file.
        """
        where = f"store {self.location}: table {table} is damaged"
        # every column of a sample table (fixed schema; ``campaign`` is the partition), the
        # key of a results table (columns added later may be absent from older files)
        required = SAMPLES.names[1:] if table in ("accel", "laser") else KEYS[table]
        try:
            ds = make()
            fragments = list(ds.get_fragments())
            for frag in fragments:
                have = set(frag.physical_schema.names)
                missing = [c for c in required if c not in have]
                if missing:
                    raise StoreDamaged(
                        f"{where}: its file {frag.path} has no column(s) {missing} (rewritten "
                        "outside ballast?); restore the file, or re-ingest into a new store"
                    )
        except FileNotFoundError as exc:
            raise StoreDamaged(
                f"{where}: a file its log lists is missing ({exc}; deleted outside "
                "ballast?); restore the file, or re-ingest into a new store"
            ) from None
        except (pa.ArrowInvalid, OSError) as exc:
            if isinstance(exc, OSError) and not isinstance(exc, pa.ArrowException):
                raise
            raise StoreDamaged(f"{where}: a file is unreadable ({exc})") from None
        return ds

    def dataset(
        self, table: str, version: int | None = None, as_of: datetime | str | None = None
    ) -> pads.Dataset:
        """A table (at a version or time) as a pyarrow dataset over its active Parquet files.

        Read through pyarrow rather than ``DeltaTable.to_pyarrow_dataset``: after a merge in the
        same process, the latter makes the interpreter abort at exit (delta-rs issue 2184).
        DuckDB, pandas and polars read this dataset directly.
        """
        dt = self.table(table, version, as_of)
        schema = TABLES[table]
        if dt is None:
            return pads.dataset(schema.empty_table())
        uris = dt.file_uris()
        if not uris:
            return pads.dataset(schema.empty_table())
        if self.remote:
            fs = arrow_filesystem(self.storage_options or {})
            files = [u.split("://", 1)[1] for u in uris]
            base = self.uri(table).split("://", 1)[1]
        else:
            fs = None
            files = [u.removeprefix("file://") for u in uris]
            base = self.uri(table)
        part = dt.metadata().partition_columns
        return self._checked(
            table,
            lambda: pads.dataset(
                files,
                schema=schema,
                format="parquet",
                filesystem=fs,
                partitioning=pads.partitioning(
                    pa.schema([schema.field(c) for c in part]), flavor="hive"
                )
                if part
                else None,
                partition_base_dir=base if part else None,
            ),
        )

    def read(
        self,
        table: str,
        version: int | None = None,
        filters=None,
        as_of: datetime | str | None = None,
    ) -> pa.Table:
        """A table as Arrow (empty with its schema before the first write).

        ``version`` is a Delta version number, ``as_of`` a time (the version current then).
        """
        return self.dataset(table, version, as_of).to_table(filter=filters)

    def check(self, *tables: str) -> None:
        """Open every file of the tables' current versions before a write commits anything:
        a damaged table stops the run with the store as it was.

        Raises
        ------
        StoreDamaged
            A table's log or one of its files is damaged (named).
        """
        for table in tables:
            self.dataset(table)

    def version(self, table: str) -> int | None:
        """The table's current version, None before the first write."""
        dt = self.table(table)
        return None if dt is None else dt.version()

    def _retry(self, attempt_write):
        """Run a read-compute-commit function until it commits without a conflict."""
        for attempt in range(COMMIT_ATTEMPTS):
            try:
                return attempt_write()
            except (CommitFailedError, DeltaError) as exc:
                if not _is_conflict(exc) or attempt == COMMIT_ATTEMPTS - 1:
                    raise
                time.sleep(random.uniform(0.01, 0.05) * 2 ** min(attempt, 5))
        raise AssertionError("unreachable")

    def stage_campaign(self, table: str, campaign: str, data: pa.Table) -> bool:
        """Add one ingest's rows to a campaign's partition of a sample table, in one commit.

        The partition keeps the rows of earlier ingests (other ``input_hash`` values) until
        :meth:`prune_campaign`, so readers of the latest committed ingest never see a partition
        that a crash has half replaced. Returns False (nothing committed) when the partition
        already holds these inputs: a commit is whole, so a hash present is a hash complete.
        """
        data = data.cast(TABLES[table])
        new_hash = set(pc.unique(data["input_hash"]).to_pylist())

        def attempt() -> bool:
            self._create(table)
            have = self.dataset(table).to_table(
                columns=["input_hash"], filter=pc.field("campaign") == campaign
            )
            if new_hash <= set(pc.unique(have["input_hash"]).to_pylist()):
                return False
            write_deltalake(
                self.uri(table),
                data,
                mode="append",
                partition_by=["campaign"],
                storage_options=self.storage_options,
                commit_properties=self.commit_properties(campaign),
            )
            return True

        return self._retry(attempt)

    def prune_campaign(self, table: str, campaign: str, keep: str | None) -> bool:
        """Remove a campaign's rows of every ``input_hash`` but ``keep`` (None: all), in one
        commit; False (nothing committed) when there are none."""

        def attempt() -> bool:
            dt = self.table(table)
            if dt is None:
                return False
            where = pc.field("campaign") == campaign
            if keep is not None:
                where = where & (pc.field("input_hash") != keep)
            if not self.dataset(table).to_table(columns=["campaign"], filter=where).num_rows:
                return False
            predicate = f"campaign = '{campaign}'"
            if keep is not None:
                predicate += f" AND input_hash != '{keep}'"
            dt.delete(predicate=predicate, commit_properties=self.commit_properties(campaign))
            return True

        return self._retry(attempt)

    def merge(self, table: str, rows: pa.Table) -> int:
        """Insert rows whose natural key is new, update those whose content changed.

        Returns the number of rows written (0: nothing committed). Safe against concurrent
        writers: a commit that conflicts is recomputed against the new version and retried.
        """
        schema = TABLES[table]
        rows = rows.select(schema.names).cast(schema)
        keys = KEYS[table]
        campaigns = set(rows["campaign"].to_pylist()) if "campaign" in schema.names else set()
        campaign = next(iter(campaigns)) if len(campaigns) == 1 else None
        content = [n for n in schema.names if n in keys or n not in ("run_id", "created_at")]
        predicate = " AND ".join(
            f"(t.`{k}` = s.`{k}` OR (t.`{k}` IS NULL AND s.`{k}` IS NULL))" for k in keys
        )

        def attempt() -> int:
            dt = self._create(table)
            existing = self.dataset(table).to_table(columns=content)
            todo = rows
            if existing.num_rows:
                old = {_row_key(r, content) for r in existing.to_pylist()}
                fresh = [
                    i
                    for i, r in enumerate(rows.select(content).to_pylist())
                    if _row_key(r, content) not in old
                ]
                if not fresh:
                    return 0
                todo = rows.take(fresh)
            (
                dt.merge(
                    todo,
                    predicate=predicate,
                    source_alias="s",
                    target_alias="t",
                    commit_properties=self.commit_properties(campaign),
                )
                .when_matched_update_all()
                .when_not_matched_insert_all()
                .execute()
            )
            return todo.num_rows

        written = self._retry(attempt)
        if written:
            self._compact_if_many(table)
        return written

    def _compact_if_many(self, table: str) -> bool:
        """Compact a table whose files outnumber :data:`COMPACT_AT` (one commit, same rows:
        readers at any version see the same data). A compaction that loses a race to another
        writer's commit is left to the next merge. Returns whether it committed."""
        dt = self.table(table)
        if dt is None or len(dt.file_uris()) <= COMPACT_AT:
            return False
        try:
            dt.optimize.compact(commit_properties=self.commit_properties())
        except (CommitFailedError, DeltaError) as exc:
            if not _is_conflict(exc):
                raise
            return False
        return True

    def lease(self, campaign: str, what: str = "ingest"):
        """The writer lease of one campaign (``storage/lock.py``; a context manager)."""
        from storage.lock import CampaignLease

        root = str(self.root) if self.remote else str(Path(self.root))
        return CampaignLease(root, campaign, what, self.storage_options)

    def history(self, table: str) -> list[dict]:
        """Commits of a table, newest first (with their ``ballast.*`` tags)."""
        dt = self.table(table)
        return [] if dt is None else list(dt.history())

    def tables(self) -> list[str]:
        """The tables that have been written."""
        return [t for t in TABLES if self.table(t) is not None]


def _ms(t: datetime | str) -> float:
    if isinstance(t, str):
        t = datetime.fromisoformat(t)
    return t.timestamp() * 1e3


def _first_commit_ms(dt: DeltaTable) -> float:
    return min(h["timestamp"] for h in dt.history())
