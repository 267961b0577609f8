"""One round of the loop on a synthetic passage: calibrate, diagnose, add the verdict's
effect, calibrate again (shared by the hidden-effect tests)."""

from __future__ import annotations

from dataclasses import dataclass

from pipeline.calibration.fit import Calibration, calibrate
from pipeline.diagnosis import Diagnosis, diagnose
from pipeline.diagnosis.diagnose import effects_of, with_effects
from pipeline.physics.model import Model
from pipeline.synth.campaign import PassageSpec
from tests.support.synthetic import fit_model, noisy_record, truth_passage


@dataclass
class Round:
    model: Model
    calibration: Calibration
    diagnosis: Diagnosis


def passage_with(effects, speed_factor: float = 1.0, train: str = "regional-2L7C"):
    return PassageSpec(
        "P1", 110.0, train=train, effects=tuple(effects), true_speed_factor=speed_factor
    )


def record_for(passage: PassageSpec, seed: int = 0):
    t, w = truth_passage(passage)
    return noisy_record(t, w, seed)[0]


def loop(passage: PassageSpec, rec, start_effects=(), rounds: int = 3) -> list[Round]:
    """Diagnose from ``start_effects`` and add each verdict's effects until none/unexplained."""
    model = fit_model(passage, list(start_effects), rec)
    cal = calibrate(model, rec, identify=False)
    out = []
    for _ in range(rounds):
        d = diagnose(model, rec, cal)
        out.append(Round(model, cal, d))
        if d.verdict in ("none", "unexplained"):
            break
        model = with_effects(model, effects_of(d.verdict))  # one effect, or a pair
        start = dict(d.best_refit.values) if d.best_refit is not None else cal.values
        cal = calibrate(model, rec, identify=False, start_values=start)
    return out
