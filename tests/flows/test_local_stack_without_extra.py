"""Issue 25: ``python -m flows.local_stack up`` without the ``[stack]`` extra is exit 2 naming
the extra and the missing module, before any service starts; never a traceback.

The extra's modules are made missing in the child process only (``sys.modules[name] = None``,
which is what ``import`` and ``importlib.util.find_spec`` see for a module that is not
installed), and the module is run as ``-m`` runs it (``runpy``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from flows import local_stack

REPO = Path(__file__).resolve().parents[2]
#: ``python -m flows.local_stack ARGS`` with the modules of argv[1] (comma-separated) missing
WITHOUT = """
import runpy, sys
for name in sys.argv[1].split(","):
    sys.modules[name] = None
sys.argv = ["flows.local_stack", *sys.argv[2:]]
runpy.run_module("flows.local_stack", run_name="__main__", alter_sys=True)
"""


def _up_without(blocked: str, state: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", WITHOUT, blocked, "up", "--state", str(state), "--no-install"]
    return subprocess.run([*cmd, *args], cwd=REPO, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    ("blocked", "named"),
    [("boto3", "'boto3'"), ("moto", "'moto.server'"), ("distributed", "'distributed'")],
)
def test_up_without_the_stack_extra_names_it(tmp_path, blocked, named):
    state = tmp_path / "stack"
    r = _up_without(blocked, state, "--dask-workers", "2")
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and "ModuleNotFoundError" not in r.stderr, r.stderr
    assert "the [stack] extra is not installed" in r.stderr, r.stderr
    assert named in r.stderr and "pip install -e '.[stack]'" in r.stderr, r.stderr
    # nothing started, nothing recorded: no service to stop, no state file
    assert not (state / local_stack.STATE_FILE).exists()
    assert local_stack.load(state) == {}


def test_without_dask_workers_the_dask_modules_are_not_required(tmp_path):
    """``--dask-workers 0`` runs no Dask: only boto3 and moto are the extra's must-haves."""
    sys_modules = dict.fromkeys(local_stack.DASK_MODULES)
    with pytest.MonkeyPatch.context() as mp:
        for name, value in sys_modules.items():
            mp.setitem(sys.modules, name, value)
        if all(local_stack._importable(n) for n in local_stack.STACK_MODULES):
            local_stack.require_extra(0)  # passes: Dask is not needed
        with pytest.raises(local_stack.StackError, match="'distributed', 'prefect_dask'"):
            local_stack.require_extra(2)
