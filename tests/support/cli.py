"""Running the ``ballast`` command line in a subprocess, as a user would (shared by the tests)."""

from __future__ import annotations

import subprocess
import sys


def run_ballast(
    *args: str, env: dict | None = None, timeout: float = 900
) -> subprocess.CompletedProcess:
    """``python -m ballast ARGS`` with its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "ballast", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
