"""``monitor-structure`` (flows/monitor.py): its trigger as prefect.yaml and ``ballast serve``
declare it, the structures of a campaign folder; and (slow) on the local stack
(flows/local_stack.py: PostgreSQL, the Prefect server, ``prefect deploy --all``, a process
worker, the S3 store; no Dask), two campaigns of the series (tests/track_reference/series.py)
run through ``process-campaign/ballast`` one after the other, each completed run starting
``monitor-structure/ballast`` by its event trigger, and the second monitor run's rows in
``results/changes``: the bearings named between them, and the deck's EI, which a colder day
moved and two campaigns cannot tell from a change (said to be possibly environmental)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from flows.monitor import TRIGGER, campaign_structures
from pipeline.monitoring.estimates import COMPLIANCE, EI
from tests.support.prefect_runs import DEPLOYMENT
from tests.track_reference import series

REPO = Path(__file__).resolve().parents[2]
MONITOR = "monitor-structure/ballast"


def test_the_trigger_is_the_same_in_prefect_yaml_and_in_serve(tmp_path):
    from flows.serve import deployments

    spec = yaml.safe_load((REPO / "prefect.yaml").read_text())
    declared = [
        d for d in spec["deployments"] if d["entrypoint"] == "flows.monitor:monitor_structure"
    ]
    assert len(declared) == 1 and declared[0]["triggers"] == [TRIGGER]
    served = {(d.flow_name, d.name): d for d in deployments(str(tmp_path))}
    trigger = served[("monitor-structure", "ballast")].triggers[0]
    assert trigger.expect == set(TRIGGER["expect"])
    assert trigger.parameters == TRIGGER["parameters"]


def test_the_structures_of_a_campaign_folder_and_of_a_watched_folder(tmp_path):
    one = series.ROOT / "c0" / "campaign"
    assert campaign_structures(one) == [series.STRUCTURE_ID]
    for name in ("c0", "c1"):
        shutil.copytree(series.ROOT / name / "campaign", tmp_path / name)
    assert campaign_structures(tmp_path) == [series.STRUCTURE_ID]
    assert campaign_structures(tmp_path / "c0" / "accel") == []


def _run(stack, folder: Path) -> str:
    cmd = [sys.executable, "-m", "prefect", "deployment", "run", DEPLOYMENT]
    cmd += ["-p", f"campaign_dir={folder}"]
    out = subprocess.run(cmd, env=stack.env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stdout + out.stderr
    return next(ln.split()[-1] for ln in out.stdout.splitlines() if "UUID" in ln)


def _monitor_runs(stack) -> list[dict]:
    deps = stack.api(
        "POST", "/deployments/filter", {"deployments": {"name": {"any_": ["ballast"]}}}
    )
    dep = next(d["id"] for d in deps if d["entrypoint"].endswith(":monitor_structure"))
    body = {"flow_runs": {"deployment_id": {"any_": [dep]}}, "sort": "START_TIME_ASC"}
    return stack.api("POST", "/flow_runs/filter", body)


def _wait_for_monitor_runs(stack, n: int, timeout: float = 300) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        runs = _monitor_runs(stack)
        if len(runs) >= n:
            return [stack.wait(r["id"]) for r in runs]
        time.sleep(2)
    raise TimeoutError(f"{n} monitor-structure run(s) not started in {timeout} s")


@pytest.mark.slow
def test_monitor_structure_runs_after_each_campaign_and_fills_changes(tmp_path_factory):
    from tests.flows.test_local_stack import Stack, postgres_or_skip, stack_cli

    postgres_or_skip()
    state = tmp_path_factory.mktemp("monitor-stack")
    up = stack_cli(state, "up", "--paused", "--dask-workers", "0")
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        stack = Stack(state)
        folders = []
        for name in ("c1", "c2"):
            folders.append(state / "campaigns" / name)
            shutil.copytree(series.ROOT / name / "campaign", folders[-1])
        for k, folder in enumerate(folders, start=1):
            run = stack.wait(_run(stack, folder))
            assert run["state"]["type"] == "COMPLETED", run["state"]
            monitors = _wait_for_monitor_runs(stack, k)
            assert all(r["state"]["type"] == "COMPLETED" for r in monitors), monitors
        assert monitors[-1]["parameters"]["flow_run_id"] == f"prefect.flow-run.{run['id']}"
        rows = stack.store().read("changes").to_pylist()
        last = [r for r in rows if r["run_id"] == monitors[-1]["id"]]
        assert {(r["from_campaign"], r["to_campaign"]) for r in last} == {
            ("series-c1", "series-c2")
        }
        named = {r["param"] for r in last if r["named"] and r["real"]}
        # two campaigns give no temperature trend: the colder deck's EI (7 K, -0.3 %/K) is
        # named beside the bearings, and said to be possibly environmental
        assert named == {COMPLIANCE, EI}
        assert {r["verdict"] for r in last} == {"changed_or_environmental"}
        assert all(r["structure"] == series.STRUCTURE_ID for r in last)
    finally:
        down = stack_cli(state, "down", timeout=120)
        assert down.returncode == 0, down.stderr
