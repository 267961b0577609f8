"""Held parameters as candidates: a value the model file fixes that the record may dispute.

A model file may hold a parameter at a value (``[base] EI_Nm2 = { value = ..., fit = false }``,
or EI left at beam updating's value by a file that names no base parameter).  When the record
disputes that value, the missing "effect" is the freedom of that parameter: its sensitivity is
a direction like an absent effect's (:func:`pipeline.diagnosis.ranking.score_test`, two-sided,
one degree of freedom), and its refit is a local calibration with the parameter freed.  The
diagnosis names it by its key (``base.EI_Nm2``); ``ballast model add MODEL.toml base.EI_Nm2``
frees it in the next version (:func:`pipeline.diagnosis.loop.add_effect`).
"""

from __future__ import annotations

import math

from pipeline.calibration.fit import Calibration, calibrate
from pipeline.diagnosis.ranking import Candidate, expected_error, own_jacobian, score_test
from pipeline.diagnosis.residual import Whitener
from pipeline.physics.model import RECORD_KEYS, Model
from pipeline.signal.passage import PassageRecord

SIGNATURE = "a held parameter whose value the record disputes: freeing it lowers the residual"


def is_parameter(name: str) -> bool:
    """Whether a candidate or verdict token is a parameter key (``base.EI_Nm2``), not an
    effect name (effect names hold no dot)."""
    return "." in name


def held_parameters(model: Model, fitted: list[str]) -> list[str]:
    """Keys of the model's parameters that are held (not fitted) and could be freed: a finite
    admissible range of non-zero width; the record's own keys are always fitted."""
    out = []
    for p in model.parameters:
        lo, hi = p.bounds
        if p.key in fitted or p.key in RECORD_KEYS:
            continue
        if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
            out.append(p.key)
    return out


def scan_held(
    model: Model,
    record: PassageRecord,
    values: dict[str, float],
    fitted: list[str],
    residual_m,
    whiten: Whitener,
) -> list[Candidate]:
    """Score the freedom of each held parameter against the residual (the model's own fitted
    parameters projected off, as for an absent effect)."""
    keys = held_parameters(model, fitted)
    if not keys:
        return []
    own = own_jacobian(model, values, fitted, record.t_s)
    out = []
    for key in keys:
        direction = own_jacobian(model, values, [key], record.t_s)
        s, p, dof, step = score_test(residual_m, own, direction, [0], whiten)
        out.append(
            Candidate(
                effect=key,
                score=s,
                p_value=p,
                dof=dof,
                expected_error=expected_error(record.w_m, residual_m, direction, step),
                signature=SIGNATURE,
            )
        )
    return out


def refit_held(
    model: Model, key: str, record: PassageRecord, values: dict[str, float], fitted, seed: int
) -> Calibration:
    """A local calibration from the parent's optimum with ``key`` freed as well."""
    return calibrate(
        model,
        record,
        fit=[*fitted, key],
        method="local",
        identify=False,
        start_values=values,
        seed=seed,
        exact_polish=False,
    )
