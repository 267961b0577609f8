"""The compose stack's services on this machine, from packages: ``python -m flows.local_stack``.

``up`` starts, on 127.0.0.1 only and on free ports, one process per service of
``docker-compose.yml``: ``postgres`` (Debian's PostgreSQL, ``initdb`` in a temporary folder,
run as the ``postgres`` or ``nobody`` user when started as root; installed with apt-get when
missing and run as root), ``prefect-server`` on it, the ``deploy`` job (the
``ballast-process`` work pool and ``prefect deploy --all`` from prefect.yaml), ``minio``'s
stand-in ``moto_server`` (S3 over HTTP) and ``minio-init``'s bucket, ``dask-scheduler`` and
``dask-worker`` processes, and the ``worker`` (``prefect worker start``) with
``BALLAST_DASK_ADDRESS`` set. Every PID, port and the client environment are kept in the state
folder (``--state``, default ``$BALLAST_STACK_HOME`` or ``./.ballast-stack``); ``down`` stops
each service by its PID, newest first, and removes the database folder; ``status`` tells
which are alive and prints the environment to use the stack with (``--json``: as JSON).

The stack is ephemeral: the Prefect database and the S3 store (moto keeps objects in memory)
end with ``down``. Campaign folders are read from one folder every process sees
(``BALLAST_CAMPAIGNS``, ``<state>/campaigns`` by default); figures, MCAP archives
(``BALLAST_FILES``) and Prefect's task results (``PREFECT_LOCAL_STORAGE_PATH``) go to
``<state>/files``, emptied by ``up`` with the logs (cached task results of a store that is
gone would make a new run skip its writes). See docs/operations.md, "The local stack".
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Callable, Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STATE_ENV = "BALLAST_STACK_HOME"
BUCKET = "ballast"
POOL = "ballast-process"
DB = "prefect"
STATE_FILE = "stack.json"
START_TIMEOUT_S = 300.0
STOP_TIMEOUT_S = 20.0
#: environment variables a service must not inherit from the caller (the stack sets its own)
OWN_PREFIXES = ("PREFECT_", "AWS_", "BALLAST_")


class StackError(RuntimeError):
    """A service could not be started (the message names it and its log)."""


#: the modules ``up`` needs from the ``[stack]`` extra: always, and with Dask workers
STACK_MODULES = ("boto3", "moto.server")
DASK_MODULES = ("distributed", "prefect_dask")


def _importable(name: str) -> bool:
    """Whether a module can be found (its parent package imports) without importing it."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):  # a parent that fails to import, a blocked module
        return False


def require_extra(dask_workers: int) -> None:
    """Refuse ``up`` before anything starts when the ``[stack]`` extra is not installed.

    Raises
    ------
    StackError
        A module of the extra is missing (naming it and the extra to install).
    """
    names = STACK_MODULES + (DASK_MODULES if dask_workers else ())
    missing = [n for n in names if not _importable(n)]
    if missing:
        raise StackError(
            f"the [stack] extra is not installed (no module {', '.join(map(repr, missing))}): "
            "pip install -e '.[stack]'; nothing was started"
        )


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def state_dir(path: str | Path | None = None) -> Path:
    """The state folder: ``path``, ``$BALLAST_STACK_HOME`` or ``./.ballast-stack``."""
    return Path(path or os.environ.get(STATE_ENV, ".ballast-stack")).resolve()


def load(state: Path) -> dict:
    """The recorded stack (empty before ``up``)."""
    f = state / STATE_FILE
    return json.loads(f.read_text()) if f.is_file() else {}


def save(state: Path, info: dict) -> None:
    """Record the stack (mode 600: it holds the database password)."""
    from storage.files import write_via_temporary  # here: the module imports no store

    def write(tmp: Path) -> None:
        tmp.write_text(json.dumps(info, indent=2))
        tmp.chmod(0o600)

    write_via_temporary(state / STATE_FILE, write)


# ---- PostgreSQL binaries and user ---------------------------------------------------------


def postgres_bin() -> Path | None:
    """The folder of ``initdb`` and ``postgres`` (PATH, else Debian's newest version)."""
    found = shutil.which("initdb")
    if found:
        return Path(found).resolve().parent
    versions = sorted(
        Path("/usr/lib/postgresql").glob("*/bin/initdb"), key=lambda p: int(p.parts[-3])
    )
    return versions[-1].parent if versions else None


def ensure_postgres(install: bool = True) -> Path:
    """The PostgreSQL binaries, installed from Debian's ``postgresql`` package when missing
    (as root, with apt-get)."""
    found = postgres_bin()
    if found or not install:
        if found:
            return found
        raise StackError("PostgreSQL binaries (initdb) not found")
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        raise StackError("PostgreSQL binaries (initdb) not found; apt-get install postgresql")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "postgresql"]):
        subprocess.run(cmd, env=env, check=False, capture_output=True)
    found = postgres_bin()
    if not found:
        raise StackError("apt-get install postgresql did not provide initdb")
    return found


def db_user() -> tuple[int, int] | None:
    """(uid, gid) of the unprivileged user the database runs as when we are root, else None."""
    if os.geteuid() != 0:
        return None
    import pwd

    for name in ("postgres", "nobody"):
        try:
            pw = pwd.getpwnam(name)
        except KeyError:
            continue
        return pw.pw_uid, pw.pw_gid
    raise StackError("running as root and no 'postgres' or 'nobody' user to run PostgreSQL as")


# ---- processes ----------------------------------------------------------------------------


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (/proc), None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return None if fields[0] == "Z" else fields[19]


def alive(service: dict) -> bool:
    """Whether the service's recorded process is still the one that was started."""
    return _start_time(service["pid"]) == service["started"]


def start(
    info: dict,
    name: str,
    cmd: list[str],
    env: dict[str, str],
    user: tuple[int, int] | None = None,
    **extra,
) -> dict:
    """Start one service in its own session (process group), its output to ``logs/NAME.log``,
    and record it."""
    state = Path(info["state"])
    log = state / "logs" / f"{name}.log"
    with log.open("ab") as out:
        proc = subprocess.Popen(
            cmd,
            env=env,
            cwd=str(REPO),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            user=user[0] if user else None,
            group=user[1] if user else None,
            extra_groups=[] if user else None,
        )
    service = {"pid": proc.pid, "started": _start_time(proc.pid), "log": str(log), **extra}
    info["services"][name] = service
    save(state, info)
    return service


def wait_until(check: Callable[[], bool], what: str, service: dict, timeout: float) -> None:
    """Poll ``check`` until it holds; fail naming the service's log if it dies or times out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return
        if not alive(service):
            raise StackError(f"{what} exited; see {service['log']}")
        time.sleep(0.5)
    raise StackError(f"{what} not ready after {timeout:.0f} s; see {service['log']}")


def stop(service: dict, sig: int = signal.SIGTERM, timeout: float = STOP_TIMEOUT_S) -> None:
    """Signal the service's process group (its PID), SIGKILL it if it lingers."""
    if not alive(service):
        return
    pid = service["pid"]
    try:
        os.killpg(pid, sig)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and alive(service):
        _reap(pid)
        time.sleep(0.2)
    if alive(service):
        os.killpg(pid, signal.SIGKILL)
    _reap(pid)


def _reap(pid: int) -> None:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        pass


def run(cmd: list[str], env: dict[str, str], what: str, timeout: float = 240.0) -> str:
    """Run a one-shot job (the deploy, the database creation); its output, or StackError."""
    out = subprocess.run(
        cmd, env=env, cwd=str(REPO), capture_output=True, text=True, timeout=timeout, check=False
    )
    if out.returncode != 0:
        raise StackError(f"{what} failed ({out.returncode}): {out.stdout}\n{out.stderr}")
    return out.stdout


def port_open(port: int) -> bool:
    """Whether something accepts TCP connections on 127.0.0.1:port."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1):
            return True
    except OSError:
        return False


def http_ok(url: str) -> bool:
    """Whether ``url`` answers 200."""
    try:
        with urllib.request.urlopen(url, timeout=3) as r:
            return r.status == 200
    except OSError:
        return False


# ---- environments -------------------------------------------------------------------------


def base_env() -> dict[str, str]:
    """The caller's environment without its Prefect, AWS and ballast settings, one BLAS
    thread, and this checkout first on the import path."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(OWN_PREFIXES)}
    path = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    env.update(
        PYTHONPATH=path,
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        PREFECT_SERVER_ANALYTICS_ENABLED="false",
        PREFECT_CLI_COLORS="false",
        PREFECT_CLI_WRAP_LINES="false",
    )
    return env


def client_env(info: dict) -> dict[str, str]:
    """What a Prefect client, the worker, a Dask worker or a user's shell needs to use the
    stack: the API, the S3 store and its endpoint, the shared folders, the Dask scheduler."""
    state = Path(info["state"])
    files = state / "files"
    env = {
        "PREFECT_API_URL": f"http://127.0.0.1:{info['ports']['prefect']}/api",
        "BALLAST_STORE": f"s3://{BUCKET}/store",
        "BALLAST_FILES": str(files),
        "BALLAST_CAMPAIGNS": str(state / "campaigns"),
        "PREFECT_LOCAL_STORAGE_PATH": str(files / "prefect-results"),
        "AWS_ENDPOINT_URL": f"http://127.0.0.1:{info['ports']['s3']}",
        "AWS_ACCESS_KEY_ID": info["s3_key"],
        "AWS_SECRET_ACCESS_KEY": info["s3_secret"],
        "AWS_REGION": "us-east-1",
    }
    if "dask" in info["ports"]:
        env["BALLAST_DASK_ADDRESS"] = f"tcp://127.0.0.1:{info['ports']['dask']}"
    return env


def service_env(info: dict, name: str, **extra: str) -> dict[str, str]:
    """A service's environment: the client settings and its own PREFECT_HOME."""
    home = Path(info["state"]) / "home" / name
    home.mkdir(parents=True, exist_ok=True)
    return {**base_env(), **client_env(info), "PREFECT_HOME": str(home), **extra}


# ---- the services -------------------------------------------------------------------------


def start_postgres(info: dict, bindir: Path) -> dict:
    """``initdb`` in a fresh temporary folder (owned by the database user) and ``postgres``
    on 127.0.0.1 only, password authentication."""
    user = db_user()
    data = Path(tempfile.mkdtemp(prefix="ballast-pg-"))
    info["pgdata"] = str(data)
    pwfile = data / "pw"
    pwfile.write_text(info["db_password"] + "\n")
    if user:
        for p in (data, pwfile):
            os.chown(p, *user)
    cluster = data / "data"
    initdb = [str(bindir / "initdb"), "-D", str(cluster), "-U", DB, f"--pwfile={pwfile}"]
    initdb += ["--auth=scram-sha-256", "-E", "UTF8", "--no-locale"]
    done = subprocess.run(
        initdb,
        capture_output=True,
        text=True,
        check=False,
        user=user[0] if user else None,
        group=user[1] if user else None,
        extra_groups=[] if user else None,
    )
    pwfile.unlink()
    if done.returncode != 0:
        raise StackError(f"initdb failed: {done.stdout}\n{done.stderr}")
    port = info["ports"]["postgres"]
    cmd = [str(bindir / "postgres"), "-D", str(cluster), "-p", str(port)]
    cmd += ["-c", "listen_addresses=127.0.0.1", "-c", "unix_socket_directories="]
    cmd += ["-c", "shared_buffers=32MB", "-c", "max_connections=100"]
    return start(info, "postgres", cmd, base_env(), user=user, stop_signal=int(signal.SIGINT))


def create_database(info: dict, bindir: Path) -> None:
    """The Prefect database (``createdb``, as compose's ``POSTGRES_DB``)."""
    env = {**base_env(), "PGPASSWORD": info["db_password"]}
    args = ["-h", "127.0.0.1", "-p", str(info["ports"]["postgres"]), "-U", DB]
    ready = [str(bindir / "pg_isready"), *args, "-d", "postgres"]
    wait_until(
        lambda: subprocess.run(ready, env=env, capture_output=True, check=False).returncode == 0,
        "postgres",
        info["services"]["postgres"],
        START_TIMEOUT_S,
    )
    run([str(bindir / "createdb"), *args, DB], env, "createdb")


def database_url(info: dict) -> str:
    """The Prefect server's ``PREFECT_API_DATABASE_CONNECTION_URL``."""
    pw, port = info["db_password"], info["ports"]["postgres"]
    return f"postgresql+asyncpg://{DB}:{pw}@127.0.0.1:{port}/{DB}"


def start_prefect_server(info: dict, ui: bool) -> dict:
    """``prefect server start`` on 127.0.0.1 with the Postgres database."""
    env = service_env(
        info,
        "prefect-server",
        PREFECT_API_DATABASE_CONNECTION_URL=database_url(info),
        PREFECT_UI_ENABLED=str(ui).lower(),
    )
    port = str(info["ports"]["prefect"])
    cmd = [sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1"]
    return start(info, "prefect-server", [*cmd, "--port", port], env)


def start_s3(info: dict) -> dict:
    """``moto_server`` on 127.0.0.1 (MinIO's stand-in: S3 over HTTP, objects in memory)."""
    cmd = [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(info["ports"]["s3"])]
    return start(info, "minio", cmd, base_env())


def create_bucket(info: dict) -> None:
    """The store's bucket (compose's ``minio-init``)."""
    import boto3

    env = client_env(info)
    wait_until(lambda: port_open(info["ports"]["s3"]), "moto_server", info["services"]["minio"], 60)
    s3 = boto3.client(
        "s3",
        endpoint_url=env["AWS_ENDPOINT_URL"],
        aws_access_key_id=env["AWS_ACCESS_KEY_ID"],
        aws_secret_access_key=env["AWS_SECRET_ACCESS_KEY"],
        region_name=env["AWS_REGION"],
    )
    s3.create_bucket(Bucket=BUCKET)


def start_dask(info: dict, workers: int) -> None:
    """``dask scheduler`` and ``workers`` single-threaded ``dask worker`` processes."""
    port = str(info["ports"]["dask"])
    cmd = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1"]
    start(info, "dask-scheduler", [*cmd, "--port", port, "--no-dashboard"], base_env())
    for i in range(1, workers + 1):
        name = f"dask-worker-{i}"
        cmd = [sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}"]
        cmd += ["--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard", "--name", name]
        start(info, name, cmd, service_env(info, name))


def wait_for_dask(info: dict, workers: int) -> dict[str, str]:
    """Block until the scheduler has ``workers`` workers; their names and addresses."""
    from distributed import Client

    address = client_env(info)["BALLAST_DASK_ADDRESS"]
    sched = info["services"]["dask-scheduler"]
    wait_until(lambda: port_open(info["ports"]["dask"]), "dask scheduler", sched, 120)
    with Client(address, timeout=60) as client:
        client.wait_for_workers(workers, timeout=START_TIMEOUT_S)
        found = client.scheduler_info(n_workers=-1)["workers"]
    return {w["name"]: addr for addr, w in found.items()}


def deploy(info: dict, paused: bool = False) -> None:
    """The work pool and ``prefect deploy --all`` from prefect.yaml (compose's ``deploy``);
    ``paused``: every schedule paused (the watch and the weekly maintenance run only when
    asked for, as for measurements)."""
    env = service_env(info, "deploy")
    prefect = [sys.executable, "-m", "prefect"]
    run([*prefect, "work-pool", "create", POOL, "--type", "process", "--overwrite"], env, "pool")
    out = run([*prefect, "--no-prompt", "deploy", "--all"], env, "prefect deploy --all")
    if paused:
        pause = [*prefect, "--no-prompt", "deployment", "schedule", "pause", "--all"]
        out += run(pause, env, "pausing the schedules")
    (Path(info["state"]) / "logs" / "deploy.log").write_text(out)


def start_worker(info: dict) -> dict:
    """``prefect worker start`` on the pool (compose's ``worker``), Dask address set."""
    env = service_env(info, "worker", PREFECT_WORKER_QUERY_SECONDS="2")
    cmd = [sys.executable, "-m", "prefect", "worker", "start", "--pool", POOL]
    return start(info, "worker", cmd, env)


# ---- up, down, status ---------------------------------------------------------------------


def new_info(state: Path, dask_workers: int) -> dict:
    """The stack's record before anything starts: free ports and fresh secrets."""
    names = ("postgres", "prefect", "s3") + (("dask",) if dask_workers else ())
    return {
        "state": str(state),
        "ports": {n: free_port() for n in names},
        "db_password": secrets.token_urlsafe(18),
        "s3_key": "ballast",
        "s3_secret": secrets.token_urlsafe(18),
        "services": {},
    }


def up(
    state: Path,
    dask_workers: int = 2,
    ui: bool = False,
    install: bool = True,
    paused: bool = False,
) -> dict:
    """Start every service (stopping what started if one fails); the stack's record.

    ``dask_workers`` 0 runs no Dask (the worker's flow runs use threads), ``ui`` serves the
    Prefect UI, ``install`` allows ``apt-get install postgresql``, ``paused`` deploys with
    every schedule paused. Without the ``[stack]`` extra nothing starts (StackError)."""
    require_extra(dask_workers)
    if any(alive(s) for s in load(state).get("services", {}).values()):
        raise StackError(f"a stack is already running from {state}: run 'down' first")
    for sub in ("logs", "files", "home"):  # the last stack's: its store is gone with it
        shutil.rmtree(state / sub, ignore_errors=True)
    for sub in ("logs", "campaigns", "files"):
        (state / sub).mkdir(parents=True, exist_ok=True)
    info = new_info(state, dask_workers)
    save(state, info)
    try:
        bindir = ensure_postgres(install)
        start_postgres(info, bindir)
        start_s3(info)
        if dask_workers:
            start_dask(info, dask_workers)
        create_database(info, bindir)
        server = start_prefect_server(info, ui)
        create_bucket(info)
        health = f"{client_env(info)['PREFECT_API_URL']}/health"
        wait_until(lambda: http_ok(health), "prefect server", server, START_TIMEOUT_S)
        deploy(info, paused)
        if dask_workers:
            info["dask_workers"] = wait_for_dask(info, dask_workers)
        start_worker(info)
        save(state, info)
    except BaseException:
        down(state)
        raise
    return info


def down(state: Path) -> list[str]:
    """Stop every recorded service by its PID, newest first; remove the database folder.
    Returns the names of those that were still running."""
    info = load(state)
    stopped = []
    for name, service in reversed(list(info.get("services", {}).items())):
        if alive(service):
            stopped.append(name)
            stop(service, service.get("stop_signal", signal.SIGTERM))
    if info.get("pgdata"):
        shutil.rmtree(info["pgdata"], ignore_errors=True)
    if info:
        info["services"] = {}
        info.pop("pgdata", None)
        save(state, info)
    return stopped


def status(state: Path) -> dict:
    """Each recorded service with its PID and whether it is alive, and the client env."""
    info = load(state)
    services = {
        n: {"pid": s["pid"], "alive": alive(s), "log": s["log"]}
        for n, s in info.get("services", {}).items()
    }
    return {"services": services, "env": client_env(info) if services else {}}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m flows.local_stack up|down|status``."""
    p = argparse.ArgumentParser(prog="python -m flows.local_stack", description=__doc__)
    p.add_argument("command", choices=("up", "down", "status"))
    p.add_argument("--state", help=f"state folder (default ${STATE_ENV} or ./.ballast-stack)")
    p.add_argument("--dask-workers", type=int, default=2, help="Dask workers (0: threads)")
    p.add_argument("--ui", action="store_true", help="serve the Prefect UI too")
    p.add_argument("--no-install", action="store_true", help="never apt-get install postgresql")
    p.add_argument("--paused", action="store_true", help="deploy with every schedule paused")
    p.add_argument("--json", action="store_true", help="status as one JSON object")
    args = p.parse_args(argv)
    state = state_dir(args.state)
    try:
        if args.command == "up":
            up(state, args.dask_workers, args.ui, not args.no_install, args.paused)
        elif args.command == "down":
            print("stopped:", ", ".join(down(state)) or "nothing was running")
            return 0
    except StackError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    report = status(state)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    for name, s in report["services"].items():
        print(f"{name:<16} pid {s['pid']:<8} {'running' if s['alive'] else 'stopped'}")
    for k, v in report["env"].items():
        print(f"export {k}={v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
