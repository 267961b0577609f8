"""The stage flows: ``ingest-campaign``, ``identify-modes``, ``update-beam``,
``process-passage`` and ``maintain-store``. Each is a thin wrapper of one task of
:mod:`flows.tasks` (or of :func:`storage.maintenance.maintain`), with every constant a typed
parameter."""

from __future__ import annotations

from prefect import flow
from prefect.states import Failed

from flows import tasks
from flows.common import model_file, open_store, run_ids
from stages.errors import StageInputError
from stages.modes import OmaSettings
from storage.raw import latest_ingest
from storage.rows import latest

#: The identification's defaults (one place: stages/modes.py).
OMA = OmaSettings()


def _run_id() -> str:
    return run_ids()["flow_run_id"] or "local"


def passage_settings(
    seed: int,
    identify: bool,
    richardson: bool,
    de_maxiter: int | None,
    de_popsize: int | None,
    n_refit: int,
) -> dict:
    """The calibration and diagnosis settings of a passage (part of its cache key)."""
    return {
        "seed": seed,
        "identify": identify,
        "richardson": richardson,
        "de_options": {"maxiter": de_maxiter, "popsize": de_popsize},
        "n_refit": n_refit,
    }


@flow(name="ingest-campaign")
def ingest_campaign(campaign_dir: str, store: str | None = None, strict_qa: bool = False):
    """Validate a campaign folder and write it to the store (the raw layer and QA).

    A folder that fails validation ends the run Failed with the validation report as its
    message, and nothing is written.
    """
    try:
        return tasks.ingest(campaign_dir, store, strict_qa, _run_id())
    except StageInputError as exc:
        return Failed(message=str(exc))


@flow(name="identify-modes")
def identify_modes(
    campaign: str,
    store: str | None = None,
    i: int | None = OMA.i,
    max_order: int | None = OMA.max_order,
    n_blocks: int | None = OMA.n_blocks,
    decimate: int | None = OMA.decimate,
    preset: str = OMA.preset,
    f_min_Hz: float | None = OMA.f_min_Hz,
    f_max_Hz: float | None = OMA.f_max_Hz,
) -> dict:
    """SSI-COV modes of an ingested campaign (``poles``, ``modes``; the settings of
    :class:`stages.modes.OmaSettings`: None is chosen from the record)."""
    ingest_hash = latest_ingest(open_store(store), campaign)["input_hash"]
    settings = OmaSettings(
        i=i,
        max_order=max_order,
        n_blocks=n_blocks,
        decimate=decimate,
        preset=preset,
        f_min_Hz=f_min_Hz,
        f_max_Hz=f_max_Hz,
    ).as_dict()
    return tasks.identify(campaign, store, ingest_hash, settings, _run_id())


@flow(name="update-beam")
def update_beam(campaign: str, store: str | None = None, modes: list[int] | None = None) -> dict:
    """EI of the equivalent beam from the campaign's identified bending modes."""
    last = latest(open_store(store), "modes", campaign)
    modes_hash = last["input_hash"] if last else ""
    return tasks.beam(campaign, store, modes_hash, modes, _run_id())


@flow(name="process-passage")
def process_passage(
    campaign: str,
    passage: str,
    store: str | None = None,
    model: str | None = None,
    seed: int = 0,
    identify: bool = True,
    richardson: bool = True,
    de_maxiter: int | None = None,
    de_popsize: int | None = None,
    n_refit: int = 6,
) -> dict:
    """Calibrate, simulate and diagnose one passage under one model version (``calibrations``,
    ``ledger``, ``diagnoses``); the model defaults to the base model with bridge damping."""
    s = open_store(store)
    ingest_hash = latest_ingest(s, campaign)["input_hash"]
    ei = latest(s, "beam_updates", campaign)
    beam = {"input_hash": ei["input_hash"]} if ei else {}
    settings = passage_settings(seed, identify, richardson, de_maxiter, de_popsize, n_refit)
    return tasks.passage(
        campaign,
        passage,
        store,
        str(model_file(model, s)),
        ingest_hash,
        beam,
        settings,
        _run_id(),
    )


@flow(name="maintain-store")
def maintain_store(
    store: str | None = None,
    tables: list[str] | None = None,
    vacuum: bool = True,
    retention_hours: int = 168,
) -> list[dict]:
    """Compact and checkpoint the store's tables, and vacuum files older than the retention
    (time travel stays possible within it)."""
    from storage.maintenance import maintain

    done = maintain(
        open_store(store, _run_id()), tables, vacuum=vacuum, retention_hours=retention_hours
    )
    return [m.as_dict() for m in done]
