"""A real Prefect server and ``ballast serve`` for the end-to-end tests, started on 127.0.0.1
with a temporary PREFECT_HOME and a free port, and stopped by PID."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from tests.support.prefect_runs import api_call

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def prefect_env(home: Path, api_url: str, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env.update(
        PREFECT_HOME=str(home),
        PREFECT_API_URL=api_url,
        PREFECT_SERVER_ANALYTICS_ENABLED="false",
        PREFECT_UI_ENABLED="false",
        PREFECT_CLI_COLORS="false",
        PREFECT_CLI_WRAP_LINES="false",
        PREFECT_LOGGING_LEVEL="INFO",
        PREFECT_RUNNER_POLL_FREQUENCY="1",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        PYTHONPATH=os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep),
        **extra,
    )
    return env


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """SIGTERM the process group the process leads, SIGKILL if it lingers."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    except ProcessLookupError:
        pass


def kill(proc: subprocess.Popen) -> None:
    """SIGKILL the process group the process leads (a crash)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(10)


class Server:
    """``prefect server start`` in the background (``wait_healthy`` before use)."""

    def __init__(self, home: Path) -> None:
        self.home = home
        home.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.api_url = f"http://127.0.0.1:{self.port}/api"
        self.env = prefect_env(home, self.api_url)
        self.log = (home / "server.log").open("wb")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "prefect",
                "server",
                "start",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
            ],
            env=self.env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def wait_healthy(self) -> None:
        """Block until the API answers (the server was started in ``__init__``)."""
        home = self.home
        deadline = time.time() + 120
        while time.time() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"prefect server exited: {(home / 'server.log').read_text()}")
            try:
                with urllib.request.urlopen(f"{self.api_url}/health", timeout=2) as r:
                    if r.status == 200:
                        return
            except OSError:
                time.sleep(0.3)
        raise RuntimeError("prefect server did not become healthy in 120 s")

    def api(self, method: str, path: str, body: dict | None = None):
        return api_call(self.api_url, method, path, body)

    def flow_run(self, run_id: str) -> dict:
        return self.api("GET", f"/flow_runs/{run_id}")

    def wait(self, run_id: str, timeout: float = 300.0) -> dict:
        """Poll until the flow run is in a final state; returns the run."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            run = self.flow_run(run_id)
            if run["state"]["type"] in ("COMPLETED", "FAILED", "CRASHED", "CANCELLED"):
                return run
            time.sleep(0.5)
        raise TimeoutError(f"flow run {run_id} not finished after {timeout} s: {run['state']}")

    def deployment_ready(self, name: str, timeout: float = 90.0) -> None:
        deadline = time.time() + timeout
        while time.time() < deadline:
            found = self.api("POST", "/deployments/filter", {"limit": 50})
            if any(f"{d_flow(self, d)}/{d['name']}" == name for d in found):
                return
            time.sleep(0.5)
        raise TimeoutError(f"deployment {name} not registered in {timeout} s")

    def stop(self) -> None:
        stop(self.proc)
        self.log.close()


def d_flow(server: Server, d: dict) -> str:
    return server.api("GET", f"/flows/{d['flow_id']}")["name"]


def start_serve(server: Server, cwd: Path, log: Path, **env: str) -> subprocess.Popen:
    """``ballast serve`` against the server, in its own process group."""
    return subprocess.Popen(
        [sys.executable, "-m", "ballast", "serve"],
        cwd=cwd,
        env={**server.env, **env},
        stdout=log.open("ab"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def deployment_run_command(name: str, **params) -> list[str]:
    """``prefect deployment run NAME -p k=v ...`` (values as JSON)."""
    cmd = [sys.executable, "-m", "prefect", "deployment", "run", name]
    for k, v in params.items():
        cmd += ["-p", f"{k}={v if isinstance(v, str) else json.dumps(v)}"]
    return cmd


def run_deployment(server: Server, name: str, **params) -> subprocess.CompletedProcess:
    """Run ``prefect deployment run`` and wait for it (not for the flow run)."""
    return run_deployments(server, [(name, params)])[0]


def run_deployments(
    server: Server, calls: list[tuple[str, dict]]
) -> list[subprocess.CompletedProcess]:
    """Several ``prefect deployment run`` commands at once (each is seconds of imports)."""
    procs = [
        subprocess.Popen(
            deployment_run_command(name, **params),
            env=server.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, params in calls
    ]
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=120)
        out.append(subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    return out


def run_id_of(out: str) -> str:
    """The flow run id printed by ``prefect deployment run``."""
    for line in out.splitlines():
        if "UUID" in line:
            return line.split()[-1].strip()
    raise ValueError(f"no flow run id in: {out}")
