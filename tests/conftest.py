"""Shared fixtures: the paper's case and the location of ../shared/data.

The suite runs as two pytest workers on two cores, many of them starting ``ballast`` in a
subprocess: each process keeps one BLAS thread (pipeline/blas.py says why), set here for this
process and, through the environment, for the subprocesses.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

from tests.support.campaigns import tiny_campaign  # noqa: F401
from tests.support.demo_run import small_demo  # noqa: F401

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
threadpool_limits(1)

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("BALLAST_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture
def shared_data() -> Path:
    """../shared/data, or a skip that says why."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA} (set BALLAST_SHARED_DATA)")
    return SHARED_DATA
