"""Keeping the Delta tables fast to read: compaction, checkpoints, a vacuum that keeps history.

Each merge adds small Parquet files and one JSON log entry; readers pay for both. Compaction
rewrites the small files of a table into few large ones (one commit, same rows, so every
reader at any version sees the same data); a checkpoint summarises the log so far in one
Parquet file; vacuum deletes data files that no version younger than the retention period
references. Vacuum is what ends time travel to older versions, so it never runs with less
than the retention Delta enforces (7 days by default).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from storage.delta import CHECKPOINT_EVERY, TABLES, Store

DEFAULT_RETENTION_HOURS = 168


@dataclass
class Maintained:
    """What maintenance did to one table."""

    table: str
    version_before: int
    version_after: int
    files_before: int
    files_after: int
    checkpoint: bool
    vacuumed: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """A JSON-ready summary."""
        return {**vars(self), "vacuumed": len(self.vacuumed)}


def maintain_table(
    store: Store,
    table: str,
    *,
    target_size: int | None = None,
    vacuum: bool = True,
    retention_hours: int = DEFAULT_RETENTION_HOURS,
) -> Maintained | None:
    """Compact, checkpoint and (history-safely) vacuum one table; None if it does not exist.

    Parameters
    ----------
    store : Store
        The store (its tags go into the compaction's commit).
    table : str
        The table's name.
    target_size : int, optional
        Target file size in bytes (delta-rs' default, 100 MiB, otherwise).
    vacuum : bool
        Delete unreferenced files older than ``retention_hours``.
    retention_hours : int
        Must be at least the table's enforced retention (7 days unless configured).
    """
    dt = store.table(table)
    if dt is None:
        return None
    before, files_before = dt.version(), len(dt.file_uris())
    _short_log(dt)
    dt.optimize.compact(target_size=target_size, commit_properties=store.commit_properties())
    dt = store.table(table)
    dt.create_checkpoint()
    removed = (
        dt.vacuum(retention_hours=retention_hours, dry_run=False, enforce_retention_duration=True)
        if vacuum
        else []
    )
    dt = store.table(table)
    return Maintained(
        table, before, dt.version(), files_before, len(dt.file_uris()), True, list(removed)
    )


def _short_log(dt) -> None:
    """Give a table made before tables checkpointed every ``CHECKPOINT_EVERY`` commits that
    interval (one metadata commit; later commits then checkpoint by themselves)."""
    key = "delta.checkpointInterval"
    if key not in dt.metadata().configuration:
        dt.alter.set_table_properties({key: str(CHECKPOINT_EVERY)}, raise_if_not_exists=False)


def maintain(
    store: Store,
    tables: list[str] | None = None,
    *,
    vacuum: bool = True,
    retention_hours: int = DEFAULT_RETENTION_HOURS,
) -> list[Maintained]:
    """:func:`maintain_table` over the given tables (default: every table written so far)."""
    names = tables if tables is not None else list(TABLES)
    unknown = sorted(set(names) - set(TABLES))
    if unknown:
        raise KeyError(f"unknown table(s) {unknown}; tables: {sorted(TABLES)}")
    out = []
    for t in names:
        m = maintain_table(store, t, vacuum=vacuum, retention_hours=retention_hours)
        if m is not None:
            out.append(m)
    return out
