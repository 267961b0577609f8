"""Persistence: MCAP archive, Parquet sample tables, the versioned results store.

The results seam: every result row is built with its provenance and every latest row is read
through :mod:`storage.rows`; every figure path and every file written whole goes through
:mod:`storage.files` (docs/design.md, "The results seam")."""
