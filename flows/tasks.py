"""The Prefect tasks of the stages: each loads its inputs from the store, calls one pipeline
function and writes the result back. Their cache keys are hashes of the input contents (the
campaign files, the upstream stage's input hash, the model file, the settings), so a re-run
after a crash returns the stored results of what finished and runs only what is missing."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
from prefect import task
from prefect.cache_policies import NO_CACHE

from flows.common import content_key, file_hash, folder_hash, open_store, store_uri
from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.records import IngestError
from schemas.campaign import ManifestError

CACHE_FOR = timedelta(days=30)


class CampaignInvalid(Exception):
    """The campaign folder failed validation; the message is the validation report."""


def _key(name: str, parameters: dict[str, Any], *extra: Any) -> str:
    from storage.delta import code_version

    return content_key(name, code_version(), store_uri(parameters.get("store")), *extra)


def _ingest_key(context, p: dict[str, Any]) -> str:
    return _key("ingest", p, folder_hash(p["campaign_dir"]), p.get("strict_qa"))


@task(name="ingest", cache_key_fn=_ingest_key, cache_expiration=CACHE_FOR)
def ingest(campaign_dir: str, store: str | None, strict_qa: bool, run_id: str) -> dict:
    """Validate and read a campaign folder, then write its raw layer, QA rows and archive.

    Raises :class:`CampaignInvalid` (nothing written) when the folder fails validation, or,
    with ``strict_qa``, when QA finds an error.
    """
    from storage.mcap_archive import write_archive
    from storage.raw import write_campaign

    folder = Path(campaign_dir)
    if not (folder / "campaign.toml").is_file():
        raise CampaignInvalid(f"{folder}: no campaign.toml (not a campaign folder)")
    try:
        campaign = read_campaign(folder)
    except (ManifestError, IngestError) as exc:
        raise CampaignInvalid(f"{folder}: {exc}") from None
    errors = [f for f in campaign.findings if f.severity == "error"]
    if strict_qa and errors:
        lines = "\n".join(f"  - {f.stream}: {f.check}: {f.message}" for f in errors)
        raise CampaignInvalid(f"{folder}: {len(errors)} QA error(s) (strict_qa):\n{lines}")
    s = open_store(store, run_id)
    outcome = write_campaign(s, campaign, run_id=run_id)
    archive, _ = write_archive(s.files_root, campaign)
    return {
        "campaign": campaign.id,
        "input_hash": campaign.input_hash,
        "passages": [p.id for p in campaign.manifest.passages],
        "written": outcome.written,
        "archive": str(archive),
        "qa_errors": len(errors),
    }


def _oma_key(context, p: dict[str, Any]) -> str:
    return _key("identify-modes", p, p["campaign"], p["ingest_hash"], p["settings"])


@task(name="identify-modes", cache_key_fn=_oma_key, cache_expiration=CACHE_FOR)
def identify(campaign: str, store: str | None, ingest_hash: str, settings: dict, run_id: str):
    """SSI-COV on the campaign's ambient records; writes ``poles`` and ``modes``."""
    from pipeline.oma.identify import identify_modes
    from storage.results import oma_input, write_modes

    s = open_store(store, run_id, campaign=campaign)
    data = oma_input(s, campaign)
    result = identify_modes(data.y, data.fs, data.ids, data.y_m, data.delays_s, **settings)
    input_hash, modes = write_modes(s, campaign, result, data.ingest_hash, run_id)
    return {
        "input_hash": input_hash,
        "modes": [{k: m[k] for k in ("kind", "order", "f_Hz", "zeta")} for m in modes],
    }


def _beam_key(context, p: dict[str, Any]) -> str:
    return _key("update-beam", p, p["campaign"], p["modes_hash"], p["modes"])


@task(name="update-beam", cache_key_fn=_beam_key, cache_expiration=CACHE_FOR)
def beam(
    campaign: str, store: str | None, modes_hash: str, modes: list[int] | None, run_id: str
) -> dict:
    """EI of the equivalent beam from the latest identified bending modes (the same stage as
    ``ballast update-beam``); writes ``beam_updates`` and the findings' ``qa`` rows."""
    from storage.results import beam_update_stage

    s = open_store(store, run_id, campaign=campaign)
    latest, stage = beam_update_stage(s, campaign, modes, run_id)
    return {
        "input_hash": latest,
        "EI_Nm2": stage.update.EI_Nm2,
        "modes_used": stage.update.modes_used,
        "findings": [f.as_dict() for f in stage.findings],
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
    """Calibrate a model version on a passage (simulating it), write its ``calibrations`` and
    ``ledger`` rows, diagnose the residual and write the ``diagnoses`` row."""
    from pipeline.calibration.fit import calibrate
    from pipeline.diagnosis import diagnose
    from storage.passages import PassageJob, write_calibration, write_diagnosis

    s = open_store(store, run_id, campaign=campaign, passage=passage)
    job = PassageJob(s, campaign, passage, Path(model), run_id=run_id)
    de = {k: v for k, v in (settings.get("de_options") or {}).items() if v is not None}
    cal = calibrate(
        job.model,
        job.record,
        seed=settings["seed"],
        identify=settings["identify"],
        richardson=settings["richardson"],
        de_options=de or None,
    )
    entry = write_calibration(job, cal)
    d = diagnose(job.model, job.record, cal, n_refit=settings["n_refit"], seed=settings["seed"])
    write_diagnosis(job, d)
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
