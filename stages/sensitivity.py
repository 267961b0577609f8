"""The sensitivity stage: Sobol indices of a passage's fitted parameters (all but the record's
entry time and offset) over their declared bounds, for the peak deflection and the Eq. 19
cosine with the measured record (the paper's Table 4 for a passage).

``ballast sensitivity``, the demo and the ``process-campaign`` flow call :func:`sensitivity`;
the flow passes a ``mapper`` that runs the model in chunked tasks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pipeline.calibration.sensitivity import Correlation, Peak, sobol_indices
from pipeline.calibration.space import ParameterSpace
from pipeline.physics.model import FAST, RECORD_KEYS
from pipeline.report.figures import plot_sobol
from stages.errors import StageInputError
from stages.jobs import PassageJob, write_sensitivity

#: Without a calibration the entry time is set this far before the record's own guess (s):
#: the guess marks the first rise, the model's entry is the front at the first support.
ENTRY_LEAD_S = 0.15


@dataclass(frozen=True)
class SensitivitySettings:
    """Saltelli's base sample ``n`` (a power of 2), the seed and the processes."""

    n: int = 256
    seed: int = 0
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.n < 2 or self.n & (self.n - 1):
            raise StageInputError(f"n must be a power of 2 >= 2 (Saltelli's scheme), got {self.n}")


@dataclass(frozen=True)
class SensitivityResult:
    """The indices per output and parameter, and where they went."""

    passage: str
    model_version: str
    n: int
    runs: int
    aligned_to_calibration: bool
    outputs: dict[str, dict[str, dict[str, float]]]
    figure: str
    rows: int

    def as_json(self) -> dict:
        """The ``ballast sensitivity --json`` object."""
        return {
            "passage": self.passage,
            "model_version": self.model_version,
            "n": self.n,
            "runs": self.runs,
            "aligned_to_calibration": self.aligned_to_calibration,
            "outputs": self.outputs,
            "figure": self.figure,
        }


def varied_keys(job: PassageJob) -> list[str]:
    """The parameters the study varies: every fitted one but the record's entry and offset."""
    return [p.key for p in job.model.parameters if p.fit and p.key not in RECORD_KEYS]


def sensitivity(
    job: PassageJob,
    settings: SensitivitySettings,
    *,
    progress: Callable[[int], None] | None = None,
    mapper: Callable | None = None,
) -> SensitivityResult:
    """Sobol indices at the passage's latest calibration (its declared values and a guessed
    entry time when it has none); writes the ``sensitivity`` rows and the bar figure.

    Raises
    ------
    StageInputError
        When the model fits nothing but the entry time and offset.
    """
    values = job.latest_calibration()
    fixed = dict(values or {})
    if values is None:
        fixed["base.t_entry_s"] = job.record.entry_guess_s() - ENTRY_LEAD_S
    keys = varied_keys(job)
    if not keys:
        raise StageInputError(
            f"{job.version.spec.path}: no fitted parameter other than the entry time and offset"
        )
    result = sobol_indices(
        job.model.with_truncation(FAST),
        ParameterSpace.from_model(job.model, keys),
        job.record.t_s,
        {"peak": Peak(), "correlation": Correlation(job.record.w_m)},
        n=settings.n,
        seed=settings.seed,
        fixed=fixed,
        workers=settings.workers,
        progress=progress,
        mapper=mapper,
    )
    rows = write_sensitivity(job, result.indices)
    figure = plot_sobol(
        result.indices,
        job.figure_path("sobol"),
        title=(
            f"{job.campaign} {job.passage.id}, model {job.version.name}: Sobol indices, "
            f"N = {settings.n} ({result.runs} runs)"
        ),
    )
    return SensitivityResult(
        passage=job.passage.id,
        model_version=job.version.version_id,
        n=settings.n,
        runs=result.runs,
        aligned_to_calibration=values is not None,
        outputs=result.indices,
        figure=str(figure),
        rows=rows,
    )


def sobol_runs(job: PassageJob, settings: SensitivitySettings) -> int:
    """The model runs the study will take (for a progress bar)."""
    return settings.n * (2 * len(varied_keys(job)) + 2)
