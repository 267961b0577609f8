"""The compose stack's services run for real from packages (flows/local_stack.py): PostgreSQL,
the Prefect server on it, ``prefect deploy --all`` from prefect.yaml, a process worker, moto's
S3 endpoint holding the store, a Dask scheduler and two Dask workers, all on 127.0.0.1.

Slow, one stack for the module (started with ``python -m flows.local_stack up``, stopped with
``down``, every PID checked gone): two campaigns run at once through
``prefect deployment run 'process-campaign/ballast'``, their passages on both Dask workers,
their rows equal to a one-process run's; a Dask worker killed mid-run and the run still
completing on the other; the same two-campaign batch timed with two and with one Dask worker
(``throughput.json`` in the state folder, printed with ``-s``); the Prefect worker killed
mid-run and restarted, the re-run's finished tasks Cached; four processes writing the S3 store
at once. Without the stack (slow too, 15 s): ``ballast ingest
--store s3://...`` and the flows' ingest task write the same rows to a moto endpoint.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import pyarrow as pa
import pytest

from flows import local_stack
from pipeline.synth.campaign import PassageSpec, SynthSpec, write_synthetic_campaign
from schemas.tables import KEYS, RESULTS
from storage.delta import Store, storage_options_from_env
from tests.support.prefect_runs import DEPLOYMENT, FAST, TABLES, api_call

REPO = Path(__file__).resolve().parents[2]
#: campaign id: seed of its synthetic data. span-a2 and span-b2 carry span-a's and span-b's
#: data under new ids (no cache hit, the same work): the batch timed with one Dask worker
#: is the batch timed with two (a calibration's cost depends on its data)
CAMPAIGNS = {"span-a": 1, "span-b": 2, "span-c": 3, "span-a2": 1, "span-b2": 2, "span-f": 6}
#: relative agreement of a number computed on a Dask worker and in this process: the same
#: code on the same inputs with one BLAS thread, so only the order of floating-point sums may
#: differ (a few ulps, amplified at most by the conditioning of the fits)
ROUND_OFF = 1e-9
#: and an absolute floor for components near zero of unit-scale vectors (mode shapes: a
#: component of 1e-8 carries the round-off of the vector's unit entries)
ROUND_OFF_ABS = 1e-12


def write_campaign(root: Path, cid: str, seed: int) -> Path:
    """A synthetic campaign with two passages (one cbox, one csv laser file)."""
    spec = SynthSpec(
        campaign_id=cid,
        ambient_minutes=3.0,
        passages=(
            PassageSpec("P1", 200.0, lead_s=1.0, tail_s=1.0),
            PassageSpec("P2", 180.0, fmt="csv", lead_s=1.0, tail_s=1.0),
        ),
    )
    write_synthetic_campaign(root / cid, root / f"truth-{cid}.json", spec, seed=seed)
    return root / cid


def postgres_or_skip() -> None:
    pytest.importorskip("moto.server", reason="moto[server] not installed (pip install '.[stack]')")
    try:
        local_stack.ensure_postgres(install=os.geteuid() == 0)
    except local_stack.StackError as exc:
        pytest.skip(f"no PostgreSQL for the local stack: {exc}")


def stack_cli(state: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "flows.local_stack", *args, "--state", str(state)]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout)


class Stack:
    """The running stack as a client sees it: its environment, API calls, deployment runs."""

    def __init__(self, state: Path) -> None:
        self.state = state
        self.info = local_stack.load(state)
        home = state / "home" / "test-client"
        home.mkdir(parents=True, exist_ok=True)
        self.env = {
            **local_stack.base_env(),
            **local_stack.client_env(self.info),
            "PREFECT_HOME": str(home),
        }
        self.api_url = self.env["PREFECT_API_URL"]

    def store(self, prefix: str = "store") -> Store:
        opts = storage_options_from_env(self.env)
        return Store(f"s3://{local_stack.BUCKET}/{prefix}", storage_options=opts)

    def api(self, method: str, path: str, body: dict | None = None):
        return api_call(self.api_url, method, path, body)

    def run_campaigns(self, folders: list[Path], **params) -> list[str]:
        """``prefect deployment run 'process-campaign/ballast'`` for each folder, at once."""
        procs = []
        for folder in folders:
            cmd = [sys.executable, "-m", "prefect", "deployment", "run", DEPLOYMENT]
            for k, v in {"campaign_dir": str(folder), **FAST, **params}.items():
                cmd += ["-p", f"{k}={v if isinstance(v, str) else json.dumps(v)}"]
            procs.append(subprocess.Popen(cmd, env=self.env, stdout=subprocess.PIPE, text=True))
        ids = []
        for p in procs:
            out, _ = p.communicate(timeout=180)
            assert p.returncode == 0, out
            ids.append(next(ln.split()[-1] for ln in out.splitlines() if "UUID" in ln))
        return ids

    def wait(self, run_id: str, timeout: float = 600) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            run = self.api("GET", f"/flow_runs/{run_id}")
            if run["state"]["type"] in ("COMPLETED", "FAILED", "CRASHED", "CANCELLED"):
                return run
            time.sleep(1)
        raise TimeoutError(f"flow run {run_id} not finished in {timeout} s")

    def log_records(self, run_id: str) -> list[dict]:
        body = {"logs": {"flow_run_id": {"any_": [run_id]}}, "limit": 200}
        return self.api("POST", "/logs/filter", body)

    def logs(self, run_id: str) -> list[str]:
        return [r["message"] for r in self.log_records(run_id)]

    def passages_by_worker(self, run_ids: list[str]) -> dict[str, list[dict]]:
        """The finished passage task runs of flow runs, by the Dask worker that ran them."""
        where = {
            r["task_run_id"]: dask_workers_of([r["message"]])[0]
            for i in run_ids
            for r in self.log_records(i)
            if dask_workers_of([r["message"]])
        }
        out: dict[str, list[dict]] = {}
        for i in run_ids:
            for t in self.task_runs(i):
                if t["id"] in where and t["state"]["type"] == "COMPLETED":
                    out.setdefault(where[t["id"]], []).append(t)
        return out

    def task_runs(self, run_id: str) -> list[dict]:
        body = {"flow_runs": {"id": {"any_": [run_id]}}, "limit": 200}
        return self.api("POST", "/task_runs/filter", body)


def dask_workers_of(logs: list[str]) -> list[str]:
    """The Dask worker names the passage tasks logged (flows/common.py ``log_where``)."""
    return [m.split("on dask worker ")[1].split()[0] for m in logs if "on dask worker " in m]


def dispatch_gaps_s(runs: list[dict]) -> list[float]:
    """Seconds from one task run's end to the next one's start on the same worker: Prefect's
    and Dask's overhead per task while tasks wait for that worker."""
    runs = sorted(runs, key=lambda r: r["start_time"])
    ends = [datetime.fromisoformat(r["end_time"]) for r in runs[:-1]]
    starts = [datetime.fromisoformat(r["start_time"]) for r in runs[1:]]
    return [(s - e).total_seconds() for e, s in zip(ends, starts, strict=True)]


def wall_s(runs: list[dict]) -> float:
    start = min(datetime.fromisoformat(r["start_time"]) for r in runs)
    end = max(datetime.fromisoformat(r["end_time"]) for r in runs)
    return (end - start).total_seconds()


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    postgres_or_skip()
    state = tmp_path_factory.mktemp("stack")
    (state / "campaigns").mkdir()
    for cid, seed in CAMPAIGNS.items():
        write_campaign(state / "campaigns", cid, seed=seed)
    t0 = time.monotonic()
    up = stack_cli(state, "up", "--paused")  # no watch run during the measurements
    (state / "up.json").write_text(json.dumps({"up_s": time.monotonic() - t0}))
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        yield Stack(state)
    finally:
        services = local_stack.load(state).get("services", {})
        down = stack_cli(state, "down", timeout=120)
        assert down.returncode == 0, down.stderr
        assert not [n for n, s in services.items() if local_stack.alive(s)]


def one_process_run(folder: Path, store: str) -> None:
    """The campaign flow's stages called in this process, in order, one BLAS thread."""
    from threadpoolctl import threadpool_limits

    from flows import tasks
    from flows.common import model_file
    from flows.stage_flows import OMA, passage_settings
    from stages.modes import OmaSettings

    with threadpool_limits(1):
        ing = tasks.ingest.fn(str(folder), store, False, "one-process")
        settings = OmaSettings(OMA.i, OMA.max_order, OMA.n_blocks, OMA.decimate).as_dict()
        modes = tasks.identify.fn(ing["campaign"], store, ing["input_hash"], settings, "one")
        beam = tasks.beam.fn(ing["campaign"], store, modes["input_hash"], [1], "one")
        path = str(model_file(None, Store(store)))
        ps = passage_settings(0, False, False, FAST["de_maxiter"], FAST["de_popsize"], 1)
        for p in ing["passages"]:
            tasks.passage.fn(ing["campaign"], p, store, path, ing["input_hash"], beam, ps, "one")


def rows_by_key(store: Store, table: str, campaigns: set[str]) -> dict[tuple, dict]:
    rows = [r for r in store.read(table).to_pylist() if r["campaign"] in campaigns]
    out = {tuple(r[k] for k in KEYS[table]): r for r in rows}
    assert len(out) == len(rows), f"{table}: a natural key twice"
    return out


def _json_or_text(value):
    try:
        return json.loads(value)
    except (TypeError, ValueError):
        return value


def assert_close(got, want, where: str) -> None:
    """Equal structure and text, every number equal within round-off."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), where
        for k in want:
            assert_close(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_close(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert got == pytest.approx(want, rel=ROUND_OFF, abs=ROUND_OFF_ABS, nan_ok=True), where
    else:
        assert got == want, where


def assert_same_row(got: dict, want: dict, where: str) -> None:
    """Every content column of two rows alike (JSON columns parsed), provenance aside."""
    for col in set(want) - {"run_id", "created_at", "code_version"}:
        g, w = got[col], want[col]
        if isinstance(w, str):
            g, w = _json_or_text(g), _json_or_text(w)
        assert_close(g, w, f"{where} {col}")


@pytest.mark.slow
def test_two_campaigns_at_once_on_both_dask_workers_equal_one_process(stack, tmp_path):
    folders = [stack.state / "campaigns" / c for c in ("span-a", "span-b")]
    ids = stack.run_campaigns(folders)
    runs = [stack.wait(i) for i in ids]
    assert [r["state"]["type"] for r in runs] == ["COMPLETED"] * 2, [r["state"] for r in runs]
    workers = [w for i in ids for w in dask_workers_of(stack.logs(i))]
    assert len(workers) == 4  # every passage logged where it ran
    assert set(workers) == set(stack.info["dask_workers"]) == {"dask-worker-1", "dask-worker-2"}
    for folder in folders:
        one_process_run(folder, str(tmp_path / "one"))
    s3, one = stack.store(), Store(tmp_path / "one")
    campaigns = {"span-a", "span-b"}
    for table in TABLES:
        got, want = rows_by_key(s3, table, campaigns), rows_by_key(one, table, campaigns)
        assert got.keys() == want.keys() and want, table
        for key, row in want.items():
            assert_same_row(got[key], row, f"{table} {key}")
    by_worker = stack.passages_by_worker(ids)
    gaps = [g for rs in by_worker.values() for g in dispatch_gaps_s(rs)]
    record = {"wall_s": wall_s(runs), "gaps_s": gaps}
    (stack.state / "two-workers.json").write_text(json.dumps(record))


@pytest.mark.slow
def test_a_dask_worker_killed_mid_run_and_the_run_completes(stack):
    (run_id,) = stack.run_campaigns([stack.state / "campaigns" / "span-c"])
    deadline = time.monotonic() + 300
    while not (started := dask_workers_of(stack.logs(run_id))):
        assert time.monotonic() < deadline, "no passage started on a Dask worker"
        time.sleep(0.5)
    victim = stack.info["services"][started[0]]
    os.killpg(victim["pid"], signal.SIGKILL)  # its nanny and worker, mid-passage
    run = stack.wait(run_id)
    assert run["state"]["type"] == "COMPLETED", run["state"]
    assert not local_stack.alive(victim)
    survivor = ({"dask-worker-1", "dask-worker-2"} - {started[0]}).pop()
    # the survivor ran its own passage and the killed one's again
    assert dask_workers_of(stack.logs(run_id)).count(survivor) == 2
    s3 = stack.store()
    for table in ("calibrations", "diagnoses", "ledger"):
        assert len(rows_by_key(s3, table, {"span-c"})) == 2, table


@pytest.mark.slow
def test_throughput_with_one_dask_worker(stack):
    """After the kill above one Dask worker is left: the same batch as with two."""
    two = json.loads((stack.state / "two-workers.json").read_text())
    folders = [stack.state / "campaigns" / c for c in ("span-a2", "span-b2")]
    ids = stack.run_campaigns(folders)
    runs = [stack.wait(i) for i in ids]
    assert [r["state"]["type"] for r in runs] == ["COMPLETED"] * 2
    by_worker = stack.passages_by_worker(ids)
    assert len(by_worker) == 1  # the killed worker got nothing
    (passages,) = by_worker.values()
    assert len(passages) == 4
    gaps = dispatch_gaps_s(passages) + two["gaps_s"]
    report = {
        "campaigns_per_hour_two_workers": 2 * 3600 / two["wall_s"],
        "campaigns_per_hour_one_worker": 2 * 3600 / wall_s(runs),
        "ratio": wall_s(runs) / two["wall_s"],
        "passage_task_s": sorted(t["total_run_time"] for t in passages),
        "gap_between_tasks_s": sorted(gaps),
        "up_s": json.loads((stack.state / "up.json").read_text())["up_s"],
        "load_average": os.getloadavg(),
    }
    (stack.state / "throughput.json").write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
    assert all(g >= 0 for g in gaps)  # one task at a time per single-threaded worker


def kill_tree(pid: int) -> None:
    """SIGKILL a process and every process under it (a crashed machine)."""
    import psutil

    parent = psutil.Process(pid)
    procs = [*parent.children(recursive=True), parent]
    for p in procs:
        p.kill()
    psutil.wait_procs(procs, timeout=20)


@pytest.mark.slow
def test_the_prefect_worker_killed_mid_run_and_restarted(stack):
    (crashed,) = stack.run_campaigns([stack.state / "campaigns" / "span-f"])
    deadline = time.monotonic() + 300
    while not [
        t
        for t in stack.task_runs(crashed)
        if t["name"].startswith("process-passage") and t["state"]["type"] == "COMPLETED"
    ]:
        assert time.monotonic() < deadline, "no passage finished"
        time.sleep(0.5)
    kill_tree(stack.info["services"]["worker"]["pid"])  # the worker and its flow run
    done = [t["name"] for t in stack.task_runs(crashed) if t["state"]["type"] == "COMPLETED"]
    local_stack.start_worker(local_stack.load(stack.state))
    (rerun,) = stack.run_campaigns([stack.state / "campaigns" / "span-f"])
    assert stack.wait(rerun)["state"]["type"] == "COMPLETED"
    states = {t["name"]: t["state"]["name"] for t in stack.task_runs(rerun)}
    for stage in ("ingest", "identify-modes", "update-beam"):
        (state,) = [s for n, s in states.items() if n.rsplit("-", 1)[0] == stage]
        assert state == "Cached", stage
    # what had finished before the crash (the stages and at least one passage) came back
    assert len(done) >= 4 and list(states.values()).count("Cached") >= len(done), states
    s3 = stack.store()
    for table in ("calibrations", "diagnoses", "ledger"):
        assert len(rows_by_key(s3, table, {"span-f"})) == 2, table


def _writer(env: dict, k: int, n_batches: int) -> None:
    os.environ.update(env)
    store = Store(f"s3://{local_stack.BUCKET}/concurrent").tagged(run_id=f"w{k}")
    for b in range(n_batches):
        # writers share half their keys: the same rows reach the table from two writers
        store.merge("ledger", ledger_rows([f"P{k}-{b}", f"P{(k + 1) % 4}-{b}"]))


def ledger_rows(passages: list[str]) -> pa.Table:
    now = datetime.now(UTC)
    base = {"run_id": "r", "campaign": "c", "model_version": "v1", "input_hash": "h"}
    base |= {"code_version": "0", "created_at": now, "model_name": "base", "parent": None}
    rows = [{**base, "passage": p, "error": 0.1, "correlation": 0.99} for p in passages]
    return pa.Table.from_pylist(rows, schema=RESULTS["ledger"])


@pytest.mark.slow
def test_four_processes_write_the_s3_store_at_once(stack):
    env = {k: v for k, v in stack.env.items() if k.startswith("AWS_")}
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(env, k, 5)) for k in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(300)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    store = stack.store("concurrent")
    assert len(rows_by_key(store, "ledger", {"c"})) == 4 * 5  # every key once, none lost
    writers = {h["ballast.run_id"] for h in store.history("ledger") if h["operation"] == "MERGE"}
    assert len(writers) >= 2 and writers <= {"w0", "w1", "w2", "w3"}


@pytest.fixture
def s3_endpoint(tmp_path):
    """moto's S3 server on a free loopback port with the store's bucket; the AWS settings."""
    pytest.importorskip("moto.server", reason="moto[server] not installed (pip install '.[stack]')")
    import boto3

    port = local_stack.free_port()
    cmd = [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)]
    log = (tmp_path / "moto.log").open("wb")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    env = {
        "AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}",
        "AWS_ACCESS_KEY_ID": "ballast",
        "AWS_SECRET_ACCESS_KEY": "not-a-secret",
        "AWS_REGION": "us-east-1",
    }
    try:
        deadline = time.monotonic() + 60
        while not local_stack.port_open(port):
            assert proc.poll() is None and time.monotonic() < deadline, "moto_server did not start"
            time.sleep(0.2)
        boto3.client(
            "s3",
            endpoint_url=env["AWS_ENDPOINT_URL"],
            aws_access_key_id=env["AWS_ACCESS_KEY_ID"],
            aws_secret_access_key=env["AWS_SECRET_ACCESS_KEY"],
            region_name=env["AWS_REGION"],
        ).create_bucket(Bucket=local_stack.BUCKET)
        yield env
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(20)
        log.close()


def content(store: Store, table: str) -> list[tuple]:
    """A table's rows without their provenance of time and run, sorted."""
    t = store.read(table)
    cols = [c for c in t.column_names if c not in ("run_id", "created_at", "flow_run_id")]
    return sorted(tuple(map(str, r.values())) for r in t.select(cols).to_pylist())


@pytest.mark.slow
def test_cli_ingest_and_the_flows_ingest_write_the_same_rows_to_s3(
    s3_endpoint, tiny_campaign, tmp_path, monkeypatch
):
    from flows import tasks

    cli_env = {**local_stack.base_env(), **s3_endpoint, "BALLAST_FILES": str(tmp_path / "f1")}
    cmd = [sys.executable, "-m", "ballast", "ingest", str(tiny_campaign), "--json"]
    cli = subprocess.run(
        [*cmd, "--store", "s3://ballast/cli"], env=cli_env, capture_output=True, text=True
    )
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["store"] == "s3://ballast/cli"
    for k, v in {**s3_endpoint, "BALLAST_FILES": str(tmp_path / "f2")}.items():
        monkeypatch.setenv(k, v)
    flow = tasks.ingest.fn(str(tiny_campaign), "s3://ballast/flow", False, "flow-run")
    assert flow["written"]
    opts = storage_options_from_env(s3_endpoint)
    by_cli = Store("s3://ballast/cli", storage_options=opts)
    by_flow = Store("s3://ballast/flow", storage_options=opts)
    assert by_cli.tables() == by_flow.tables() and {"accel", "laser"} <= set(by_cli.tables())
    for table in by_cli.tables():
        assert content(by_cli, table) == content(by_flow, table), table
    # the archive went to $BALLAST_FILES, named by the same input hash from both
    (a1,) = (tmp_path / "f1").rglob("*.mcap")
    (a2,) = (tmp_path / "f2").rglob("*.mcap")
    assert a1.relative_to(tmp_path / "f1") == a2.relative_to(tmp_path / "f2")
