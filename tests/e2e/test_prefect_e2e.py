"""End to end through a real Prefect server: ``ballast serve`` serves the deployments and
``prefect deployment run 'process-campaign/ballast'`` processes synthetic campaigns.

One server session (module fixture) shows: parameters of the wrong type or name refused with
Prefect's message; an invalid campaign folder ending the run Failed with the validation report
and nothing written; a campaign processed one passage first and then whole, the second run
doing only what was missing (the finished tasks come back Cached); time travel to the version
before it; a re-run committing nothing. The slow test adds a run killed mid-way (the serving
process and its flow run, SIGKILL) and re-run together with a second campaign: both land whole
with no duplicates; and the scheduled deployment's watched folder processed as sub-runs.
"""

import shutil
import time
from datetime import UTC, datetime
from pathlib import Path

import psutil
import pyarrow.compute as pc
import pytest

from pipeline.synth.campaign import PassageSpec, SynthSpec, write_synthetic_campaign
from schemas.tables import KEYS
from storage.delta import Store
from tests.e2e.prefect_server import (
    REPO,
    Server,
    kill,
    run_deployment,
    run_deployments,
    run_id_of,
    start_serve,
    stop,
)
from tests.support.prefect_runs import DEPLOYMENT, FAST, TABLES

PER_PASSAGE = ("calibrations", "diagnoses", "ledger")


def spec(cid: str, passages: tuple[PassageSpec, ...]) -> SynthSpec:
    return SynthSpec(campaign_id=cid, ambient_minutes=3.0, passages=passages)


def write_campaigns(root: Path) -> dict:
    """Campaign A (two passages) and an invalid copy of it; returns A's truth."""
    a = spec(
        "span-a",
        (
            PassageSpec("P1", 200.0, lead_s=1.0, tail_s=1.0),
            PassageSpec("P2", 200.0, fmt="csv", lead_s=1.0, tail_s=1.0),
        ),
    )
    truth = write_synthetic_campaign(root / "a", root / "truth-a.json", a, seed=1)
    shutil.copytree(root / "a", root / "bad")
    manifest = (root / "bad" / "campaign.toml").read_text()
    (root / "bad" / "campaign.toml").write_text(manifest.replace("span_m = ", "span_metres = "))
    return truth


def write_more_campaigns(root: Path) -> None:
    """Campaign B (a second, longer passage: a window to kill the run in) and C (one)."""
    b = spec(
        "span-b",
        (
            PassageSpec("P1", 200.0, lead_s=1.0, tail_s=1.0),
            PassageSpec("P2", 120.0, fmt="csv", lead_s=1.0, tail_s=3.0),
        ),
    )
    c = spec("span-c", (PassageSpec("P1", 180.0, lead_s=1.0, tail_s=1.0),))
    write_synthetic_campaign(root / "b", root / "truth-b.json", b, seed=2)
    write_synthetic_campaign(root / "c", root / "truth-c.json", c, seed=3)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    server = Server(root / "prefect")  # starts while the campaigns are written
    procs = {}
    try:
        truth_a = write_campaigns(root)
        server.wait_healthy()
        env = {"BALLAST_STORE": str(root / "store"), "BALLAST_CAMPAIGNS": str(root / "watched")}
        procs["serve"] = start_serve(server, REPO, root / "serve.log", **env)
        server.deployment_ready(DEPLOYMENT)
        yield {"root": root, "server": server, "procs": procs, "env": env, "truth_a": truth_a}
    finally:
        if "serve" in procs:
            stop(procs["serve"])
        server.stop()


def counts(store: Store, campaign: str) -> dict[str, int]:
    return {t: store.read(t, filters=pc.field("campaign") == campaign).num_rows for t in TABLES}


def task_states(server: Server, flow_run_id: str) -> dict[str, str]:
    runs = server.api(
        "POST", "/task_runs/filter", {"flow_runs": {"id": {"any_": [flow_run_id]}}, "limit": 50}
    )
    return {r["name"]: (r["state"] or {}).get("name") for r in runs}


def trigger(server: Server, campaign_dir, **params) -> str:
    r = run_deployment(server, DEPLOYMENT, campaign_dir=str(campaign_dir), **FAST, **params)
    assert r.returncode == 0, r.stdout + r.stderr
    return run_id_of(r.stdout)


def check_campaign(store: Store, cid: str, n: int, flow_run_id: str) -> None:
    got = counts(store, cid)
    assert got["beam_updates"] == 1 and got["modes"] >= 2, (cid, got)
    assert all(got[t] == n for t in PER_PASSAGE), (cid, got)
    for t in TABLES:  # no natural key twice, in any table
        rows = store.read(t)
        keys = list(zip(*(rows[k].to_pylist() for k in KEYS[t]), strict=True))
        assert len(keys) == len(set(keys)), t
    diag = store.read("diagnoses", filters=pc.field("campaign") == cid)
    assert sorted(diag["passage"].to_pylist()) == [f"P{k + 1}" for k in range(n)]
    assert flow_run_id in set(diag["run_id"].to_pylist())  # rows carry their flow run
    tags = [h for h in store.history("diagnoses") if h.get("ballast.flow_run_id") == flow_run_id]
    assert tags and tags[0]["ballast.campaign"] == cid and tags[0]["ballast.code_version"]


def test_process_campaign_through_a_real_prefect_server(session):
    root, server = session["root"], session["server"]
    store = Store(root / "store")

    # at once: a parameter of the wrong type, one of the wrong name, an invalid campaign
    # folder, and campaign A's first passage
    wrong_type, wrong_name, bad_run, one_run = run_deployments(
        server,
        [
            (DEPLOYMENT, {"campaign_dir": str(root / "a"), "seed": "abc"}),
            (DEPLOYMENT, {"campaign_dir": str(root / "a"), "sed": 1}),
            (DEPLOYMENT, {"campaign_dir": str(root / "bad"), **FAST}),
            (DEPLOYMENT, {"campaign_dir": str(root / "a"), "passages": ["P1"], **FAST}),
        ],
    )
    # refused with Prefect's message
    assert wrong_type.returncode != 0
    assert "Validation failed for field 'seed'" in wrong_type.stdout + wrong_type.stderr
    assert "'abc' is not of type 'integer'" in wrong_type.stdout + wrong_type.stderr
    assert wrong_name.returncode != 0
    assert "parameters were specified but not found on the deployment: 'sed'" in (wrong_name.stdout)
    # the invalid folder: the run Failed with the validation report, and nothing written
    bad_id, one_id = run_id_of(bad_run.stdout), run_id_of(one_run.stdout)
    bad = server.wait(bad_id, timeout=120)
    assert bad["state"]["type"] == "FAILED"
    assert "problem(s) in the campaign folder" in bad["state"]["message"]
    assert "span_m" in bad["state"]["message"] and "span_metres" in bad["state"]["message"]
    one = server.wait(one_id, timeout=180)
    assert one["state"]["type"] == "COMPLETED", one["state"]
    for t in (*TABLES, "accel", "laser", "qa", "runs"):
        assert not [h for h in store.history(t) if h.get("ballast.flow_run_id") == bad_id], t
    assert store.read("runs").column("campaign").to_pylist() == ["span-a"]
    assert counts(store, "span-a")["ledger"] == 1
    before = {t: store.version(t) for t in TABLES}
    snapshot = {t: store.read(t) for t in TABLES}
    time.sleep(0.01)
    moment = datetime.now(UTC)

    # the whole campaign: only the missing passage runs, the rest comes from the cache
    whole = trigger(server, root / "a")
    assert server.wait(whole, timeout=180)["state"]["type"] == "COMPLETED"
    states = task_states(server, whole)
    assert {v for k, v in states.items() if not k.startswith("process-passage")} == {"Cached"}
    assert sorted(v for k, v in states.items() if k.startswith("process-passage")) == [
        "Cached",
        "Completed",
    ]
    check_campaign(store, "span-a", 2, whole)
    modes = store.read("modes", filters=pc.field("campaign") == "span-a").to_pylist()
    f1 = min(m["f_Hz"] for m in modes if m["kind"] == "bending" and m["order"] == 1)
    f1_true = min(m["f_Hz"] for m in session["truth_a"]["modes"] if m["kind"] == "bending")
    assert abs(f1 - f1_true) < 0.02 * f1_true  # the first bending mode within 2 %

    # time travel: each table at the version (and the time) before that run
    for t in PER_PASSAGE:
        assert store.read(t).num_rows == snapshot[t].num_rows + 1
        assert store.read(t, version=before[t]).equals(snapshot[t]), t
        assert store.read(t, as_of=moment).equals(snapshot[t]), t

    # the same campaign again: Completed, and not one commit
    now = {t: store.version(t) for t in TABLES}
    third = server.wait(trigger(server, root / "a"), timeout=120)
    assert third["state"]["type"] == "COMPLETED"
    assert {t: store.version(t) for t in TABLES} == now


@pytest.mark.slow
def test_killed_run_reruns_whole_alongside_a_second_campaign(session):
    root, server = session["root"], session["server"]
    store = Store(root / "store")
    write_more_campaigns(root)
    first = trigger(server, root / "b")
    deadline = time.time() + 240
    while time.time() < deadline:
        states = task_states(server, first)
        if any(k.startswith("process-passage") and v == "Completed" for k, v in states.items()):
            break
        time.sleep(0.2)
    serve = session["procs"]["serve"]
    children = psutil.Process(serve.pid).children(recursive=True)
    kill(serve)
    for c in children:  # a flow run outside the process group would be ours too: by PID
        if c.is_running():
            c.kill()
    psutil.wait_procs(children, timeout=10)
    assert server.flow_run(first)["state"]["type"] == "RUNNING"  # it never finished
    assert counts(store, "span-b")["diagnoses"] == 1, "not killed mid-way"
    session["procs"]["serve"] = start_serve(server, REPO, root / "serve.log", **session["env"])
    server.deployment_ready(DEPLOYMENT)

    calls = [(DEPLOYMENT, {"campaign_dir": str(root / x), **FAST}) for x in ("b", "c")]
    again, other = (run_id_of(r.stdout) for r in run_deployments(server, calls))
    runs = [server.wait(rid, timeout=300) for rid in (again, other)]
    assert [r["state"]["type"] for r in runs] == ["COMPLETED", "COMPLETED"]
    states = task_states(server, again)
    assert {v for k, v in states.items() if not k.startswith("process-passage")} == {"Cached"}
    assert sorted(v for k, v in states.items() if k.startswith("process-passage")) == [
        "Cached",
        "Completed",
    ]
    check_campaign(store, "span-b", 2, again)
    check_campaign(store, "span-c", 1, other)

    # the scheduled deployment's watched folder: every campaign in it, here all known already
    # (campaign a is processed by the default test; again here when this test runs alone)
    assert server.wait(trigger(server, root / "a"), timeout=300)["state"]["type"] == "COMPLETED"
    for x in ("a", "c"):
        shutil.copytree(root / x, root / "watched" / x)
    now = {t: store.version(t) for t in TABLES}
    r = run_deployment(server, "process-campaign/watch", **FAST)
    assert r.returncode == 0, r.stdout + r.stderr
    watch_id = run_id_of(r.stdout)
    watched = server.wait(watch_id, timeout=180)
    assert watched["state"]["type"] == "COMPLETED", watched["state"]
    subs = server.api(
        "POST", "/flow_runs/filter", {"flow_runs": {"parent_flow_run_id": {"any_": [watch_id]}}}
    )
    assert sorted(f["state"]["type"] for f in subs) == ["COMPLETED", "COMPLETED"]  # one each
    assert {t: store.version(t) for t in TABLES} == now  # nothing new to commit
