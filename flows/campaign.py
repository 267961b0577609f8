"""``process-campaign``: a campaign folder from ingest to its ledger, each passage a task.

Ingest, identification and beam updating run in order; then every passage is submitted as a
task (with retries) to the task runner (threads, processes or a Dask cluster: see
:func:`flows.common.campaign_task_runner`); an optional Sobol sweep per passage is cut into
chunks of ``chunk_size`` model runs, one task each. A folder that holds campaign folders
instead of a ``campaign.toml`` (the watched folder of the scheduled deployment) processes each
of them as a sub-run.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from prefect import flow, get_run_logger
from prefect.states import Failed

from flows import tasks
from flows.common import campaign_task_runner, log_where, model_file, open_store
from flows.stage_flows import OMA, _run_id, passage_settings
from stages.errors import StageInputError
from stages.modes import OmaSettings

DEFAULT_CHUNK = 200  # model runs per sweep task: docs/operations.md, "Overhead per task"


def _chunked_map(func, rows: np.ndarray, chunk_size: int) -> np.ndarray:
    futures = [
        tasks.sweep_chunk.submit(func, rows[i : i + chunk_size])
        for i in range(0, len(rows), chunk_size)
    ]
    return np.concatenate([f.result() for f in futures])


def _sensitivity(
    store: str | None, campaign: str, passage: str, model: str, n: int, seed: int, chunk: int
) -> int:
    """The sensitivity stage (:func:`stages.sensitivity.sensitivity`) on one passage, the
    model runs in chunked tasks; rows written (0 when the model fits nothing but the record's
    entry time and offset)."""
    from stages.jobs import PassageJob
    from stages.sensitivity import SensitivitySettings, sensitivity

    settings = SensitivitySettings(n=n, seed=seed)  # a bad n fails the run, named
    s = open_store(store, _run_id(), campaign=campaign, passage=passage)
    job = PassageJob(s, campaign, passage, Path(model), run_id=_run_id())
    mapper = functools.partial(_chunked_map, chunk_size=chunk)
    try:
        return sensitivity(job, settings, mapper=mapper).rows
    except StageInputError:  # nothing fitted but the entry time and offset
        return 0


def _campaign_folders(folder: Path) -> list[Path]:
    return sorted(p.parent for p in folder.glob("*/campaign.toml"))


@flow(name="process-campaign", task_runner=campaign_task_runner())
def process_campaign(
    campaign_dir: str,
    store: str | None = None,
    model: str | None = None,
    passages: list[str] | None = None,
    strict_qa: bool = False,
    oma_i: int | None = OMA.i,
    oma_max_order: int | None = OMA.max_order,
    oma_blocks: int | None = OMA.n_blocks,
    oma_decimate: int | None = OMA.decimate,
    beam_modes: list[int] | None = None,
    seed: int = 0,
    identify: bool = True,
    richardson: bool = True,
    de_maxiter: int | None = None,
    de_popsize: int | None = None,
    n_refit: int = 6,
    sobol_n: int = 0,
    chunk_size: int = DEFAULT_CHUNK,
    passage_retries: int = 2,
):
    """Ingest a campaign folder, identify its modes, update the beam and process every passage.

    Parameters
    ----------
    campaign_dir : str
        The campaign folder (or a folder of campaign folders).
    store : str, optional
        Store folder or ``s3://`` URI (default ``$BALLAST_STORE`` or ``./ballast-store``).
    model : str, optional
        Model version file for the passages (default: base model with bridge damping).
    passages : list of str, optional
        Only these passages (default all).
    strict_qa : bool
        QA errors fail the validation too.
    oma_i, oma_max_order, oma_blocks, oma_decimate : int or None
        SSI-COV block rows, largest order, uncertainty blocks, decimation (None: chosen from
        the record, see :class:`stages.modes.OmaSettings`).
    beam_modes : list of int, optional
        Bending modes the beam is updated with (default all identified).
    seed, identify, richardson, de_maxiter, de_popsize, n_refit : calibration and diagnosis
        settings (see ``pipeline.calibration.fit.calibrate`` and ``pipeline.diagnosis``).
    sobol_n : int
        Saltelli base sample of a Sobol study per passage (0: none).
    chunk_size : int
        Model runs per task of the Sobol sweep.
    passage_retries : int
        Retries of a failed passage task.
    """
    logger = get_run_logger()
    folder = Path(campaign_dir)
    if not (folder / "campaign.toml").is_file() and folder.is_dir():
        subs = _campaign_folders(folder)
        logger.info("%s: %d campaign folder(s) to process", folder, len(subs))
        out, failed = {}, []
        from prefect.runtime import flow_run

        for sub in subs:
            params = {**flow_run.parameters, "campaign_dir": str(sub)}
            state = process_campaign(**params, return_state=True)
            if state.is_failed():
                failed.append(f"{sub.name}: {state.message}")
            else:
                out[sub.name] = state.result()
        if failed:
            return Failed(message="\n".join(failed))
        return {"campaigns": out}
    run_id = _run_id()
    try:
        ing = tasks.ingest(campaign_dir, store, strict_qa, run_id)
    except StageInputError as exc:
        return Failed(message=str(exc))
    campaign = ing["campaign"]
    settings = OmaSettings(oma_i, oma_max_order, oma_blocks, oma_decimate).as_dict()
    modes = tasks.identify(campaign, store, ing["input_hash"], settings, run_id)
    beam = tasks.beam(campaign, store, modes["input_hash"], beam_modes, run_id)
    path = str(model_file(model, open_store(store)))
    psettings = passage_settings(seed, identify, richardson, de_maxiter, de_popsize, n_refit)
    ids = passages if passages is not None else ing["passages"]
    unknown = sorted(set(ids) - set(ing["passages"]))
    if unknown:
        return Failed(
            message=f"campaign {campaign!r} has no passage(s) {unknown} (parameter passages)"
        )
    task = tasks.passage.with_options(
        retries=passage_retries, retry_delay_seconds=1, on_running=[log_where]
    )
    futures = [
        task.submit(campaign, p, store, path, ing["input_hash"], beam, psettings, run_id)
        for p in ids
    ]
    results = [f.result() for f in futures]
    swept = {}
    if sobol_n > 0:
        for p in ids:
            swept[p] = _sensitivity(store, campaign, p, path, sobol_n, seed, chunk_size)
    logger.info("campaign %s: %d passage(s) processed", campaign, len(results))
    return {
        "campaign": campaign,
        "input_hash": ing["input_hash"],
        "modes": modes["modes"],
        "EI_Nm2": beam["EI_Nm2"],
        "passages": results,
        "sensitivity_rows": swept,
    }
