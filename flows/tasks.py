"""The Prefect tasks of the stages: each loads its inputs from the store, calls one pipeline
function and writes the result back. Their cache keys are hashes of the input contents (the
campaign files, the upstream stage's input hash, the model file, the settings), so a re-run
after a crash returns the stored results of what finished and runs only what is missing."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import numpy as np
from prefect import task
from prefect.cache_policies import NO_CACHE

from flows.common import content_key, file_hash, folder_hash, open_store, store_uri

CACHE_FOR = timedelta(days=30)


def _key(name: str, parameters: dict[str, Any], *extra: Any) -> str:
    from storage.delta import code_version

    return content_key(name, code_version(), store_uri(parameters.get("store")), *extra)


def _ingest_key(context, p: dict[str, Any]) -> str:
    return _key("ingest", p, folder_hash(p["campaign_dir"]), p.get("strict_qa"))


@task(name="ingest", cache_key_fn=_ingest_key, cache_expiration=CACHE_FOR)
def ingest(campaign_dir: str, store: str | None, strict_qa: bool, run_id: str) -> dict:
    """The ingest stage (:func:`stages.ingest.ingest`): a campaign folder validated and read,
    its raw layer, QA rows and archive written.

    Raises :class:`stages.errors.StageInputError` (nothing written) when the folder fails
    validation, or, with ``strict_qa``, when QA finds an error.
    """
    from stages.ingest import IngestSettings
    from stages.ingest import ingest as ingest_stage

    s = open_store(store, run_id)
    result = ingest_stage(s, campaign_dir, IngestSettings(strict_qa=strict_qa), run_id=run_id)
    return {
        "campaign": result.campaign.id,
        "input_hash": result.campaign.input_hash,
        "passages": [p.id for p in result.campaign.manifest.passages],
        "written": result.written,
        "archive": result.archive,
        "qa_errors": result.qa_errors,
    }


def _oma_key(context, p: dict[str, Any]) -> str:
    return _key("identify-modes", p, p["campaign"], p["ingest_hash"], p["settings"])


@task(name="identify-modes", cache_key_fn=_oma_key, cache_expiration=CACHE_FOR)
def identify(campaign: str, store: str | None, ingest_hash: str, settings: dict, run_id: str):
    """The identification stage (:func:`stages.modes.identify`): ``poles``, ``modes`` and the
    stabilization figure."""
    from stages.modes import OmaSettings
    from stages.modes import identify as identify_stage

    s = open_store(store, run_id, campaign=campaign)
    result = identify_stage(s, campaign, OmaSettings(**settings), run_id=run_id)
    return {
        "input_hash": result.input_hash,
        "modes": [{k: m[k] for k in ("kind", "order", "f_Hz", "zeta")} for m in result.modes],
    }


def _beam_key(context, p: dict[str, Any]) -> str:
    return _key("update-beam", p, p["campaign"], p["modes_hash"], p["modes"])


@task(name="update-beam", cache_key_fn=_beam_key, cache_expiration=CACHE_FOR)
def beam(
    campaign: str, store: str | None, modes_hash: str, modes: list[int] | None, run_id: str
) -> dict:
    """The beam-updating stage (:func:`stages.beam.update_beam`): ``beam_updates``, the
    findings' ``qa`` rows and the objective figure."""
    from stages.beam import BeamSettings, update_beam

    s = open_store(store, run_id, campaign=campaign)
    settings = BeamSettings(modes=tuple(modes) if modes else None)
    result = update_beam(s, campaign, settings, run_id=run_id)
    update = result.stage.update
    return {
        "input_hash": result.input_hash,
        "EI_Nm2": update.EI_Nm2,
        "modes_used": update.modes_used,
        "findings": [f.as_dict() for f in result.stage.findings],
    }


def _passage_key(context, p: dict[str, Any]) -> str:
    return _key(
        "process-passage",
        p,
        p["campaign"],
        p["passage"],
        p["ingest_hash"],
        p["beam"],
        file_hash(p["model"]),
        p["settings"],
    )


@task(name="process-passage", cache_key_fn=_passage_key, cache_expiration=CACHE_FOR)
def passage(
    campaign: str,
    passage: str,
    store: str | None,
    model: str,
    ingest_hash: str,
    beam: dict,
    settings: dict,
    run_id: str,
) -> dict:
    """The passage stages (:mod:`stages.passages`): calibrate a model version on a passage,
    write its ``calibrations`` and ``ledger`` rows, diagnose the residual and write the
    ``diagnoses`` row."""
    from stages.passages import (
        CalibrationSettings,
        DiagnosisSettings,
        calibrate_passage,
        diagnose_passage,
        open_passage,
    )

    s = open_store(store, run_id, campaign=campaign, passage=passage)
    job = open_passage(s, campaign, passage, model, run_id=run_id)
    cal_settings = CalibrationSettings(
        seed=settings["seed"],
        identify=settings["identify"],
        richardson=settings["richardson"],
        de_options=settings.get("de_options"),
    )
    cal, entry = calibrate_passage(job, cal_settings)
    diag_settings = DiagnosisSettings(n_refit=settings["n_refit"], seed=settings["seed"])
    d = diagnose_passage(job, diag_settings, calibration=cal).diagnosis
    return {
        "passage": passage,
        "model_version": job.version.version_id,
        "error": entry["error"],
        "noise_floor": entry["noise_floor"],
        "verdict": d.verdict,
    }


@task(name="sweep-chunk", cache_policy=NO_CACHE)
def sweep_chunk(func, rows: np.ndarray) -> np.ndarray:
    """One chunk of a parameter sweep: ``func`` on each row (a chunk carries real work: see
    docs/operations.md for the chunk size)."""
    return np.array([func(r) for r in rows])
