"""The loop on the committed reference passages (tests/reference/data, made by the independent
FE and modal codes of tests/reference/): read a case's campaign folder as a user's, run the
product's loop (:func:`pipeline.diagnosis.loop.diagnose_until_done`) from the base model, and
check each calibration against the same model with one parameter held at its true value."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from pipeline.calibration.fit import Calibration, calibrate
from pipeline.diagnosis.loop import Round, diagnose_until_done, version_from_text
from pipeline.ingest.campaign import read_campaign
from pipeline.physics.effects import ParamSetting
from pipeline.physics.model import BridgeCase, Model
from pipeline.signal.passage import PassageRecord, campaign_record

DATA = Path(__file__).resolve().parents[1] / "reference" / "data"
#: What beam updating gives for the reference structure, about (the truth is 1.3068e11 N m^2):
#: the loop starts from it, as it would from ``ballast update-beam``.
EI_START = 1.30e11
#: A free calibration may end this much (relative) above one with a parameter held at its true
#: value: the searches stop at a relative cost change of 1e-10, and the Richardson step moves
#: the two optima by different amounts of the grid's error (a few 1e-4 of the error).
HELD_RTOL = 2e-3


@dataclass(frozen=True)
class ReferenceCase:
    """One committed reference passage and what was hidden in it."""

    name: str
    record: PassageRecord
    case: BridgeCase
    truth: dict

    @property
    def hidden(self) -> list[str]:
        return list(self.truth["hidden_effects"])

    @property
    def true_values(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.truth["params"].items()}


@cache
def load_case(name: str) -> ReferenceCase:
    """The case's record (through the field readers) and its base case at :data:`EI_START`."""
    folder = DATA / name
    campaign = read_campaign(folder / "campaign")
    truth = json.loads((folder / "truth.json").read_text())
    pid = campaign.manifest.passages[0].id
    record = campaign_record(campaign, pid)
    case = BridgeCase.for_passage(campaign.manifest, pid, EI_START, (record.x_m,))
    return ReferenceCase(name, record, case, truth)


def base_text(effects: tuple[str, ...] = ()) -> str:
    """A model file: the base with EI fitted within +-50 %, and ``effects`` at their defaults."""
    lines = [
        'name = "base"',
        "[base]",
        f"EI_Nm2 = {{ value = {EI_START!r}, fit = true, bounds = "
        f"[{0.5 * EI_START!r}, {1.5 * EI_START!r}] }}",
    ]
    lines += [f"[effects.{e}]" for e in effects]
    return "\n".join(lines) + "\n"


def run_loop(
    rc: ReferenceCase,
    folder: Path,
    start_effects: tuple[str, ...] = (),
    max_rounds: int = 4,
    time_varying: bool = True,
) -> list[Round]:
    """The product's loop on the case from ``start_effects``, model files written to
    ``folder``."""
    version = version_from_text(base_text(start_effects), folder / "base.toml")

    def child_path(parent, effect: str) -> Path:
        return folder / f"{parent.name or 'model'}+{effect}.toml"

    return diagnose_until_done(
        version,
        rc.case,
        rc.record,
        child_path=child_path,
        identify=False,
        time_varying=time_varying,
        max_rounds=max_rounds,
    )


def held_at_truth(model: Model, rc: ReferenceCase, cal: Calibration) -> dict[str, float]:
    """For every fitted parameter with a true value, the error of the same model calibrated
    with that parameter held at it, the others free: a local search from the true values (in
    the true optimum's basin, wherever the free search ended)."""
    truth = rc.true_values
    at_truth = dict(cal.values, **{k: truth[k] for k in cal.fitted if k in truth})
    out = {}
    for key in cal.fitted:
        if key not in truth:
            continue
        owner, name = key.split(".", 1)
        fixed = model_with_held(model, owner, name, truth[key])
        out[key] = calibrate(
            fixed, rc.record, method="local", identify=False, start_values=at_truth
        ).error
    return out


def model_with_held(model: Model, owner: str, name: str, value: float) -> Model:
    """``model`` with ``owner.name`` held (not fitted) at ``value``."""
    base = model.settings("base")
    effects = [(cls, model.settings(cls.name)) for cls in model.effects]

    def held(settings: dict[str, ParamSetting]) -> dict[str, ParamSetting]:
        s = dict(settings)
        s[name] = ParamSetting(value, False, s[name].bounds)
        return s

    if owner == "base":
        base = held(base)
    else:
        effects = [(c, held(s) if c.name == owner else s) for c, s in effects]
    return Model(model.case, effects, base=base, dx_m=model.dx_m)
