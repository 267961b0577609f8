"""The loop's writes: each round of :func:`pipeline.diagnosis.loop.diagnose_until_done` on a
passage (the model version it made, its calibration, its diagnosis, the figure) into the store.
``ballast demo`` runs the loops in worker processes and writes them here."""

from __future__ import annotations

from pathlib import Path

from pipeline.diagnosis.loop import Round
from stages.jobs import PassageJob, write_calibration, write_diagnosis
from stages.passages import diagnosis_figure
from storage.files import write_text_via_temporary


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file (unchanged files are not touched)."""
    if path.is_file() and path.read_text() == text:
        return
    write_text_via_temporary(path, text)


def write_rounds(job: PassageJob, rounds: list[Round]) -> list[dict]:
    """Write every round of a passage's loop: the model file the loop made (beside its
    parent), the ``calibrations``, ``ledger`` and ``diagnoses`` rows, and the diagnosis figure.

    Parameters
    ----------
    job : PassageJob
        The passage with the loop's starting version.
    rounds : list of Round
        The loop's rounds, in order.

    Returns
    -------
    list of dict
        One step per round: model file and version, effects, error, noise floor, cosine,
        verdict and its reason, the calibrated parameters, the figure.
    """
    steps = []
    for r in rounds:
        path = Path(r.version.spec.path)
        if r.text is not None:
            write_atomic(path, r.text)
        step = job if r.text is None else PassageJob(job.store, job.campaign, job.passage.id, path)
        cal = write_calibration(step, r.calibration)
        write_diagnosis(step, r.diagnosis)
        figure = diagnosis_figure(step, r.diagnosis, r.calibration.simulated_m)
        steps.append(
            {
                "model": str(path),
                "model_version": r.version.version_id,
                "model_name": r.version.name,
                "effects": [c.name for c in r.model.effects],
                "error": r.calibration.error,
                "noise_floor": r.calibration.noise_floor,
                "correlation": r.calibration.correlation,
                "verdict": r.diagnosis.verdict,
                "reason": r.diagnosis.reason,
                "params": cal["params"],
                "figure": str(figure),
            }
        )
    return steps
