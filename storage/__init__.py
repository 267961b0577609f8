"""Persistence: MCAP archive, Parquet sample tables, the versioned results store."""
