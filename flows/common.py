"""What every flow shares: the store a run writes to (tagged with the run), content hashes for
the task caches, and the task runner chosen by the environment."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
from pathlib import Path
from typing import Any

from storage.delta import Store
from storage.files import write_text_via_temporary

DASK_ADDRESS_ENV = "BALLAST_DASK_ADDRESS"
TASK_RUNNER_ENV = "BALLAST_TASK_RUNNER"


def run_ids() -> dict[str, str | None]:
    """The current flow run's id, name and deployment (None outside a run)."""
    from prefect.runtime import deployment, flow_run

    return {
        "flow_run_id": flow_run.id,
        "flow_run_name": flow_run.name,
        "deployment": deployment.name,
    }


def open_store(root: str | None, run_id: str | None = None, **tags: str | None) -> Store:
    """The store at ``root`` (``$BALLAST_STORE`` or ``./ballast-store`` by default), its commits
    tagged with the flow run (``run_id``: the flow run id the rows carry)."""
    ids = run_ids()
    return Store(root).tagged(run_id=run_id or ids["flow_run_id"], **ids, **tags)


def store_uri(root: str | None) -> str:
    """A store's location as written in cache keys (absolute for a folder)."""
    return Store(root).location


def content_key(*parts: Any) -> str:
    """SHA-256 of the canonical JSON of ``parts``: a cache key from input contents."""
    return hashlib.sha256(
        json.dumps(parts, sort_keys=True, default=str, separators=(",", ":")).encode()
    ).hexdigest()


def folder_hash(folder: str | Path) -> str:
    """SHA-256 over (relative path, SHA-256) of every file under a folder, sorted."""
    from pipeline.ingest.campaign import sha256_file

    root = Path(folder)
    h = hashlib.sha256()
    for p in sorted(x for x in root.rglob("*") if x.is_file()):
        h.update(f"{p.relative_to(root).as_posix()}\0{sha256_file(p)}\n".encode())
    return h.hexdigest()


def file_hash(path: str | Path | None) -> str | None:
    """SHA-256 of a file's bytes (None for no file)."""
    if path is None:
        return None
    from pipeline.ingest.campaign import sha256_file

    return sha256_file(Path(path))


def campaign_task_runner(env: dict[str, str] | None = None):
    """The task runner of the campaign flow, chosen by the environment.

    ``BALLAST_DASK_ADDRESS=tcp://host:8786``: a :class:`prefect_dask.DaskTaskRunner` on that
    scheduler (its workers run the passages); else ``BALLAST_TASK_RUNNER=processes`` for a
    process pool on this machine; else threads.
    """
    env = dict(os.environ) if env is None else env
    address = env.get(DASK_ADDRESS_ENV)
    if address:
        from prefect_dask import DaskTaskRunner

        return DaskTaskRunner(address=address)
    kind = env.get(TASK_RUNNER_ENV, "threads")
    if kind == "processes":
        from prefect.task_runners import ProcessPoolTaskRunner

        return ProcessPoolTaskRunner()
    if kind != "threads":
        raise ValueError(f"{TASK_RUNNER_ENV}={kind!r}: expected 'threads' or 'processes'")
    from prefect.task_runners import ThreadPoolTaskRunner

    return ThreadPoolTaskRunner()


def where_running() -> str:
    """The Dask worker running this code (``dask worker NAME at ADDRESS``), else this
    process (``process PID on HOST``)."""
    distributed = sys.modules.get("distributed")  # a Dask worker has imported it
    try:
        worker = distributed.get_worker() if distributed else None
    except ValueError:
        worker = None
    if worker is None:
        return f"process {os.getpid()} on {socket.gethostname()}"
    return f"dask worker {worker.name} at {worker.address}"


def log_where(task, task_run, state) -> None:
    """A task hook (``on_running``): log where the task run runs (:func:`where_running`).

    Defined here, in an importable module, because Dask pickles hooks by reference and the
    deployments load ``flows/campaign.py`` from its path."""
    from prefect.logging.loggers import task_run_logger

    task_run_logger(task_run, task).info("%s running on %s", task_run.name, where_running())


DEFAULT_MODEL = 'name = "base"\n[effects.bridge_damping]\n'


def model_file(model: str | None, store: Store) -> Path:
    """The model version file a run uses: ``model``, or the base model with bridge damping
    (written once to ``<files>/models/base.toml``)."""
    if model is not None:
        path = Path(model)
        if not path.is_file():
            raise FileNotFoundError(f"model file {path} not found (parameter model)")
        return path
    path = Path(store.files_root) / "models" / "base.toml"
    if not path.is_file() or path.read_text() != DEFAULT_MODEL:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_via_temporary(path, DEFAULT_MODEL)
    return path
