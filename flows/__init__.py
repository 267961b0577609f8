"""Thin Prefect flows over the pipeline functions."""
