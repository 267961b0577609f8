"""A held base parameter is tested like a candidate (issue 23): a model file that holds EI at
a biased value is told that the record disputes it, and freeing it is the next version.

The record is the independent FE passage ``none_s00`` (tests/reference/data: nothing hidden,
so the only thing wrong with a base model holding EI 0.5 % high is the held value)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.calibration.fit import calibrate
from pipeline.diagnosis.diagnose import COMPLETE_RATIO, diagnose, effects_of
from pipeline.diagnosis.held import held_parameters
from pipeline.diagnosis.loop import add_effect, diagnose_until_done, version_from_text
from schemas.model_spec import ModelFileError
from tests.support.reference_cases import load_case


def held_base(tmp: Path, ei: float):
    text = f'name = "base"\n[base]\nEI_Nm2 = {{ value = {ei!r}, fit = false }}\n'
    return version_from_text(text, tmp / "base.toml")


def test_a_biased_held_EI_is_named_and_freed(tmp_path):
    rc = load_case("none_s00")
    ei_true = rc.true_values["base.EI_Nm2"]
    version = held_base(tmp_path, 1.005 * ei_true)
    rounds = diagnose_until_done(
        version,
        rc.case,
        rc.record,
        child_path=lambda parent, v: tmp_path / f"{parent.name}+{v}.toml",
        identify=False,
        time_varying=False,
        max_rounds=3,
    )
    first, last = rounds[0].diagnosis, rounds[-1].diagnosis
    assert first.verdict == "base.EI_Nm2", first.reason
    assert "disputes the held base.EI_Nm2" in first.reason
    assert effects_of(first.verdict) == ()
    # freed, EI goes back to the FE's within the grid's own bias (docs/diagnosis.md: 1e-4)
    freed = rounds[1].calibration.values["base.EI_Nm2"]
    assert abs(freed / ei_true - 1) < 1e-3
    assert "base.EI_Nm2" in rounds[1].calibration.fitted
    assert last.verdict == "none", last.reason
    assert last.error < COMPLETE_RATIO * last.noise_floor


def test_EI_held_at_the_truth_is_not_disputed(tmp_path):
    rc = load_case("none_s00")
    version = held_base(tmp_path, rc.true_values["base.EI_Nm2"])
    model = version.build(rc.case)
    assert held_parameters(model, ["base.t_entry_s", "base.offset_m"]) == ["base.EI_Nm2"]
    cal = calibrate(model, rc.record, identify=False)
    d = diagnose(model, rc.record, cal, time_varying=False)
    assert d.verdict == "none", d.reason
    held = next(c for c in d.candidates if c.effect == "base.EI_Nm2")
    assert held.dof == 1


def test_model_add_frees_a_held_parameter(tmp_path):
    version = held_base(tmp_path, 1.3e11)
    child, text = add_effect(version, "base.EI_Nm2", tmp_path / "child.toml")
    assert "EI_Nm2 = { value = 130000000000.0, fit = true }" in text
    assert child.name == "base+free:base.EI_Nm2"
    with pytest.raises(ModelFileError, match="already fitted"):
        add_effect(child, "base.EI_Nm2", tmp_path / "again.toml")
    with pytest.raises(ModelFileError, match="no such parameter"):
        add_effect(version, "base.nothing", tmp_path / "no.toml")


@pytest.mark.slow
def test_a_biased_held_EI_is_named_on_the_track_reference_record(tmp_path):
    # the same on tests/track_reference's none_s00 (another code: the continuous track, real
    # axles, a 1/f wander), the model holding the record's own form (axles, held track)
    from tests.support.track_cases import open_case

    tc = open_case("none_s00", tmp_path / "store")
    ei_true = tc.true_values["base.EI_Nm2"]
    text = (
        f'name = "base"\n[base]\nEI_Nm2 = {{ value = {1.005 * ei_true!r}, fit = false }}\n'
        "[effects.axle_loads]\n[effects.held_track]\n"
    )
    model = version_from_text(text, tmp_path / "held.toml").build(tc.case)
    cal = calibrate(model, tc.record, identify=False)
    d = diagnose(model, tc.record, cal, time_varying=False, workers=2)
    assert d.verdict == "base.EI_Nm2", d.reason
    assert d.best_refit.values["base.EI_Nm2"] == pytest.approx(ei_true, rel=1e-3)
    assert d.best_refit.error < COMPLETE_RATIO * d.best_refit.noise_floor
