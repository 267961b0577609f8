"""Build an expensive test input once per test session, shared by every pytest-xdist worker.

A session fixture runs once per worker; this runs once per ``pytest`` invocation. The first
worker to ask builds the folder under an exclusive lock (``fcntl.flock``) in the directory the
workers' temporary folders share; the others wait for it and then read the same folder, which
the tests treat as read-only.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest


def built_once(
    tmp_path_factory: pytest.TempPathFactory, name: str, build: Callable[[Path], None]
) -> Path:
    """``<shared tmp>/<name>``, made by ``build(folder)`` the first time any worker asks.

    A build that fails leaves no folder behind, so the next asker builds it again (and fails
    with its own error).
    """
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    folder = root / f"once-{name}"
    done = root / f"once-{name}.done"
    with open(root / f"once-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            try:
                build(folder)
            except BaseException:
                shutil.rmtree(folder, ignore_errors=True)
                raise
            done.touch()
    return folder
