"""Synthetic passage records for calibration tests: simulated by pipeline/synth on a grid twice
as fine as the fit's, read by two lasers with their noise and 1420 code quantization, and turned
into a record by the same function as field data."""

from __future__ import annotations

import numpy as np

from pipeline.ingest.optoncdt import code_to_mm
from pipeline.physics.effects import ParamSetting
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import Train
from pipeline.signal.passage import passage_record
from pipeline.synth.campaign import (
    TRAIN_TABLES,
    PassageSpec,
    SynthSpec,
    default_lasers,
    laser_distances,
    simulate_passage,
)
from pipeline.synth.formats import laser_codes

SPEC = SynthSpec()
EI_START = 1.30e11  # what beam updating gives, about; the truth is SPEC.EI_Nm2


def truth_passage(passage: PassageSpec):
    """``(t_s, w_m)`` of the true deflection (cached by the caller)."""
    t, w, _, _ = simulate_passage(SPEC, passage)
    return t, w


def noisy_record(t, w, seed: int):
    """The passage record the lasers would give, and the distances they read (mm)."""
    rng = np.random.default_rng(seed)
    lasers = default_lasers(SPEC)
    d = [code_to_mm(laser_codes(x), 50.0) for x in laser_distances(SPEC, lasers, w, rng)]
    t_ns = np.arange(len(t), dtype=np.int64) * 1_000_000
    rec = passage_record(
        [t_ns] * len(lasers),
        [x / 1e3 for x in d],
        [x["y_m"] for x in lasers],
        [x["sign"] for x in lasers],
        [x["x_m"] for x in lasers],
    )
    return rec, d


def fit_model(passage: PassageSpec, effects, rec) -> Model:
    """The model a user would fit: the manifest's speed and train, EI from updating, fitted."""
    train = Train.from_manifest(passage.train, TRAIN_TABLES[passage.train])
    case = BridgeCase(
        SPEC.span_m,
        SPEC.mass_kg_m,
        EI_START,
        train,
        passage.speed_kmh / 3.6,
        (rec.x_m,),
        SPEC.track,
    )
    return Model(
        case,
        effects,
        base={"EI_Nm2": ParamSetting(EI_START, True, (0.5 * EI_START, 1.5 * EI_START))},
    )
