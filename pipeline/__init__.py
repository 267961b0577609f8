"""Domain logic of ballast: plain functions from data to data (no Prefect, no store, no CLI)."""
