"""Reading the store as an analyst: DuckDB, pandas and polars over Arrow datasets.

DuckDB scans a pyarrow dataset in place (no ``delta`` extension, so nothing is downloaded);
the dataset lists exactly the Parquet files of the Delta version asked for, so a query at an
old version or time reads what the table held then.
"""

from __future__ import annotations

from datetime import datetime

import pyarrow as pa

from storage.delta import TABLES, Store


def duckdb_connection(
    store: Store,
    version: int | None = None,
    as_of: datetime | str | None = None,
    tables: list[str] | None = None,
):
    """A DuckDB connection with one view per table of the store.

    Parameters
    ----------
    store : Store
        The store.
    version : int, optional
        Read every table at this Delta version (table versions are per table, so this is
        mostly useful with one table).
    as_of : datetime or str, optional
        Read every table as it was at this time.
    tables : list of str, optional
        The tables to expose (default: every table written so far).
    """
    import duckdb

    con = duckdb.connect()
    for name in tables if tables is not None else store.tables():
        con.register(name, store.dataset(name, version, as_of))
    return con


def sql(store: Store, query: str, **kwargs) -> pa.Table:
    """Run one SQL query over the store's tables (see :func:`duckdb_connection`)."""
    con = duckdb_connection(store, **kwargs)
    try:
        return con.sql(query).to_arrow_table()
    finally:
        con.close()


def to_pandas(store: Store, table: str, **kwargs):
    """A table as a pandas DataFrame (``kwargs``: ``version``, ``as_of``, ``filters``)."""
    return store.read(table, **kwargs).to_pandas()


def to_polars(store: Store, table: str, **kwargs):
    """A table as a polars DataFrame; polars is optional (``pip install polars``)."""
    try:
        import polars as pl
    except ImportError as exc:
        raise ImportError("reading into polars needs polars: pip install polars") from exc
    return pl.from_arrow(store.read(table, **kwargs))


__all__ = ["TABLES", "duckdb_connection", "sql", "to_pandas", "to_polars"]
