"""The results seam's rows: every result row is built here with its provenance, and every
"latest row" is read here (docs/design.md, "The results seam").

Rows are the dictionaries of :meth:`storage.delta.Store.read` (``to_pylist``); every result
table carries the provenance columns of :data:`schemas.tables.PROVENANCE` (``run_id``,
``campaign``, ``passage``, ``model_version``, ``input_hash``, ``code_version``,
``created_at``). The latest row is the one with the largest ``created_at`` (the first read of
equal ones).
"""

from __future__ import annotations

import uuid
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime

import pyarrow as pa

from schemas.tables import KEYS, PROVENANCE, RESULTS
from storage.delta import TABLES, Store, code_version


def new_run_id() -> str:
    """A fresh run id (twelve hex digits)."""
    return uuid.uuid4().hex[:12]


@dataclass(frozen=True)
class Provenance:
    """The provenance columns every result row carries.

    Parameters
    ----------
    campaign : str
        The campaign the row is about.
    input_hash : str
        The hash of what the row was computed from (an ingest's, or a stage's inputs).
    run_id : str, optional
        The run that wrote it (default: a fresh one).
    passage, model_version : str, optional
        For passage results: the passage and the model version.
    code_version : str
        The installed ballast version (default: :func:`storage.delta.code_version`).
    created_at : datetime
        When it was written (default: now, UTC).
    """

    campaign: str
    input_hash: str
    run_id: str = field(default_factory=new_run_id)
    passage: str | None = None
    model_version: str | None = None
    code_version: str = field(default_factory=code_version)
    created_at: datetime = field(default_factory=lambda: datetime.now(UTC))

    @classmethod
    def of(cls, *, campaign: str, input_hash: str, run_id: str | None = None, **more) -> Provenance:
        """A provenance whose ``run_id`` may be ``None`` (then a fresh one)."""
        return cls(campaign=campaign, input_hash=input_hash, run_id=run_id or new_run_id(), **more)


def register_table(name: str, columns: list[tuple[str, pa.DataType]], key: list[str]) -> pa.Schema:
    """Declare a result table from outside the package (a table of the package is declared in
    :mod:`schemas.tables`): its own columns follow the provenance columns.

    Parameters
    ----------
    name : str
        The table's name in the store.
    columns : list of (str, pa.DataType)
        The table's own columns.
    key : list of str
        Its natural key: a write merges on these columns (re-runs stay idempotent).

    Returns
    -------
    pa.Schema
        The table's schema.

    Raises
    ------
    ValueError
        ``name`` is already a table with another schema or key.
    """
    schema = pa.schema([*PROVENANCE, *columns])
    if name in TABLES and (not TABLES[name].equals(schema) or KEYS.get(name) != list(key)):
        raise ValueError(f"table {name!r} exists with another schema or key")
    RESULTS[name] = TABLES[name] = schema
    KEYS[name] = list(key)
    return schema


def result_table(table: str, rows: list[dict], provenance: Provenance) -> pa.Table:
    """Rows of a result table with their provenance, as Arrow with the table's schema.

    Parameters
    ----------
    table : str
        A name of :data:`schemas.tables.RESULTS`.
    rows : list of dict
        The table's own columns, one dictionary per row.
    provenance : Provenance
        The provenance every row carries.

    Returns
    -------
    pa.Table
        Ready for :meth:`storage.delta.Store.merge`.
    """
    prov = asdict(provenance)
    return pa.Table.from_pylist([{**prov, **r} for r in rows], schema=RESULTS[table])


def campaign_rows(store: Store, table: str, campaign: str, **where) -> list[dict]:
    """Every row of ``table`` for ``campaign`` whose columns equal ``where``'s values, in read
    order (empty when the table does not exist yet)."""
    return [
        r
        for r in store.read(table).to_pylist()
        if r["campaign"] == campaign and all(r[k] == v for k, v in where.items())
    ]


def campaign_ids(store: Store, table: str) -> list[str]:
    """The campaigns that have rows in ``table``, sorted."""
    return sorted({r["campaign"] for r in store.read(table).to_pylist()})


def written_order(rows: list[dict]) -> list[dict]:
    """``rows`` in the order they were written (``created_at``, stable)."""
    return sorted(rows, key=lambda r: r["created_at"])


def _newest(rows: list[dict]) -> dict | None:
    return max(rows, key=lambda r: r["created_at"]) if rows else None


def latest(store: Store, table: str, campaign: str, **where) -> dict | None:
    """The latest row of ``table`` for ``campaign`` whose columns equal ``where``'s values.

    Parameters
    ----------
    store : Store
        The store.
    table : str
        The table's name.
    campaign : str
        The campaign.
    **where
        Further columns and the values they must have (``passage="P1"``, ``stage="ingest"``).

    Returns
    -------
    dict or None
        The row with the largest ``created_at``; ``None`` when no row matches.
    """
    return _newest(campaign_rows(store, table, campaign, **where))


def latest_run(
    store: Store, table: str, campaign: str, *, same: tuple[str, ...] = ("input_hash",), **where
) -> list[dict]:
    """One run's output: the rows of :func:`latest`'s selection that share the latest row's
    ``same`` columns (modes and poles: its ``input_hash``), in read order; empty without
    rows."""
    rows = campaign_rows(store, table, campaign, **where)
    last = _newest(rows)
    return [] if last is None else [r for r in rows if all(r[k] == last[k] for k in same)]


def latest_per(store: Store, table: str, campaign: str, *keys: str, **where) -> dict[tuple, dict]:
    """The latest row for each value of ``keys`` (e.g. per passage and model version)."""
    out: dict[tuple, dict] = {}
    for r in written_order(campaign_rows(store, table, campaign, **where)):
        out[tuple(r[k] for k in keys)] = r
    return out
