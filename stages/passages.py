"""The passage stages: calibrate a model version on a passage (or on several jointly), and
diagnose it (``ballast calibrate`` and ``ballast diagnose``, the ``process-passage`` task of the
flows)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pipeline.calibration.fit import Calibration, calibrate, calibrate_joint, evaluate
from pipeline.diagnosis import Diagnosis, diagnose
from pipeline.signal.passage import PassageError
from stages.errors import StageInputError
from stages.jobs import PassageJob, latest_calibration_params, write_calibration, write_diagnosis
from storage.delta import Store
from storage.raw import NotInStore


def open_passage(
    store: Store, campaign: str, passage: str, model: str | Path, *, run_id: str | None = None
) -> PassageJob:
    """A passage and a model version from the store and the model file.

    Raises
    ------
    StageInputError
        The campaign or passage is not in the store, or its record cannot be cut.
    """
    try:
        return PassageJob(store, campaign, passage, Path(model), run_id=run_id)
    except (NotInStore, PassageError) as exc:
        raise StageInputError(str(exc)) from None


@dataclass(frozen=True)
class CalibrationSettings:
    """How a passage is calibrated (see :func:`pipeline.calibration.fit.calibrate`).

    Parameters
    ----------
    seed : int
        Seed of the global search.
    identify : bool
        Give every fitted parameter an identifiability verdict.
    richardson : bool
        Remove the grid's leading discretization error.
    de_options : dict, optional
        Overrides of the differential evolution (``maxiter``, ``popsize``).
    from_parent : bool
        Start from the parent version's latest calibration on this passage, when there is one.
    """

    seed: int = 0
    identify: bool = True
    richardson: bool = True
    de_options: dict | None = None
    from_parent: bool = True


def parent_values(job: PassageJob) -> dict[str, float] | None:
    """The parent version's latest calibration on this passage (None without one)."""
    if not job.version.parent:
        return None
    params = latest_calibration_params(job.store, job.campaign, job.passage.id, job.version.parent)
    return None if params is None else {k: v["value"] for k, v in params.items()}


def calibrate_passage(
    job: PassageJob, settings: CalibrationSettings = CalibrationSettings()
) -> tuple[Calibration, dict]:
    """Calibrate the job's model version on its passage and write the ``calibrations`` and
    ``ledger`` rows and the figure; returns the calibration and the written entry."""
    de = {k: v for k, v in (settings.de_options or {}).items() if v is not None}
    cal = calibrate(
        job.model,
        job.record,
        seed=settings.seed,
        identify=settings.identify,
        richardson=settings.richardson,
        de_options=de or None,
        start_values=parent_values(job) if settings.from_parent else None,
    )
    return cal, write_calibration(job, cal)


def calibrate_passages_jointly(
    jobs: list[PassageJob], settings: CalibrationSettings = CalibrationSettings()
) -> tuple[list[str], list[dict]]:
    """One calibration over several passages of a campaign, the structural parameters shared
    (:func:`pipeline.calibration.fit.calibrate_joint`); writes each passage's rows and figure.

    Returns
    -------
    (list of str, list of dict)
        The shared parameters and each passage's written entry.
    """
    joint = calibrate_joint([j.model for j in jobs], [j.record for j in jobs], seed=settings.seed)
    entries = [
        write_calibration(j, c, joint=True) for j, c in zip(jobs, joint.passages, strict=True)
    ]
    return list(joint.shared), entries


def stored_calibration(job: PassageJob) -> Calibration | None:
    """This version's latest stored calibration on the passage, brought back
    (:func:`pipeline.calibration.fit.evaluate`), or None."""
    params = latest_calibration_params(
        job.store, job.campaign, job.passage.id, job.version.version_id
    )
    if params is None:
        return None
    values = {k: v["value"] for k, v in params.items()}
    fitted = [k for k, v in params.items() if v.get("fitted", v.get("std") is not None)]
    std = {k: v["std"] for k, v in params.items() if v.get("std") is not None}
    return evaluate(job.model, job.record, values, fitted, std)


@dataclass(frozen=True)
class DiagnosisSettings:
    """How a passage is diagnosed (see :func:`pipeline.diagnosis.diagnose`).

    Parameters
    ----------
    n_refit : int
        Candidates refitted (the best by score).
    seed : int
        Seed of the refits.
    time_varying : bool
        Consider the time-stepping effects.
    workers : int
        Processes the refits are spread over (1: in this process).
    """

    n_refit: int = 6
    seed: int = 0
    time_varying: bool = True
    workers: int = 1


@dataclass
class PassageDiagnosis:
    """A diagnosis as written: the diagnosis, the calibration it started from, the written
    entry, the figure, and what the stage did on its own (``notes``)."""

    diagnosis: Diagnosis
    calibration: Calibration
    entry: dict
    figure: Path
    notes: list[str] = field(default_factory=list)


def diagnose_passage(
    job: PassageJob,
    settings: DiagnosisSettings = DiagnosisSettings(),
    calibration: Calibration | None = None,
) -> PassageDiagnosis:
    """Diagnose the job's model version on its passage: from ``calibration``, else its stored
    one, else a calibration made now (and written); writes the ``diagnoses`` row and the
    figure."""
    notes = []
    cal = calibration or stored_calibration(job)
    if cal is None:
        notes.append("not calibrated yet: calibrated now (calibrations and ledger rows written)")
        cal, _ = calibrate_passage(job, CalibrationSettings(seed=settings.seed, identify=False))
    evidence = structure_evidence(job.store, job.campaign, job.manifest)
    if evidence:
        notes.append(f"the structure's evidence starts these candidates' refits: {evidence}")
    d = diagnose(
        job.model,
        job.record,
        cal,
        n_refit=settings.n_refit,
        seed=settings.seed,
        time_varying=settings.time_varying,
        evidence=evidence,
        workers=settings.workers,
    )
    figure = diagnosis_figure(job, d, cal.simulated_m)
    return PassageDiagnosis(
        diagnosis=d, calibration=cal, entry=write_diagnosis(job, d), figure=figure, notes=notes
    )


def structure_evidence(store: Store, campaign: str, manifest) -> dict[str, dict[str, float]]:
    """What the campaign's ambient modes say about the supports, as start values of the
    support effects' refits in a diagnosis: beam updating's supports finding
    (:func:`stages.beam.update_beam_from_modes`, :class:`pipeline.updating.supports.SupportFit`)
    recomputed from the latest identified modes, ``{kind: {"kind.param": value, "base.EI_Nm2":
    EI}}``; empty when the campaign has no modes or its supports look pinned."""
    from stages.beam import ModeMismatch, update_beam_from_modes
    from storage.results import identified_bending

    try:
        _, bending = identified_bending(store, campaign)
        stage = update_beam_from_modes(manifest, bending, campaign)
    except (NotInStore, ModeMismatch):
        return {}
    out: dict[str, dict[str, float]] = {}
    for fit in stage.supports.fits:
        out.setdefault(
            fit.kind, {f"{fit.kind}.{fit.param}": float(fit.value), "base.EI_Nm2": fit.EI_Nm2}
        )
    return out


def diagnosis_figure(job: PassageJob, d: Diagnosis, simulated_m) -> Path:
    """The diagnosis figure of a passage and version (measured, model, residual, windows)."""
    from pipeline.report.figures import plot_diagnosis

    return plot_diagnosis(
        d,
        job.record,
        simulated_m,
        job.figure_path("diagnosis"),
        title=(
            f"{job.campaign} {job.passage.id}, model {job.version.name}: error "
            f"{d.error:.4g} ({d.error / d.noise_floor:.2f} x noise floor); verdict {d.verdict}"
        ),
    )
