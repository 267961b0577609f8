"""The fit's Jacobian columns that need no simulation (pipeline/calibration/fit.py,
``_Residual.jacobian``): the record's baseline (one everywhere) and the train's entry time
(``-dy/dt``), against forward differences of the same residual; and a model whose output hook
is not additive differences them as every other parameter."""

from dataclasses import dataclass

import numpy as np
import pytest

import pipeline.calibration.fit as fit
from pipeline.calibration.space import ParameterSpace
from pipeline.physics.effects import Effect
from pipeline.physics.model import FAST
from pipeline.signal.noise import noise_model
from pipeline.synth.campaign import PassageSpec
from tests.support.synthetic import SPEC, fit_model, noisy_record, truth_passage

PASSAGE = PassageSpec("P1", 110.0, effects=(("bridge_damping", {"zeta": 0.02}),))
KEYS = ("base.EI_Nm2", "base.t_entry_s", "base.offset_m", "bridge_damping.zeta")


def residual(effects=("bridge_damping",)):
    t, w = truth_passage(PASSAGE)
    rec, _ = noisy_record(t, w, 0)
    model = fit_model(PASSAGE, list(effects), rec).with_truncation(FAST)
    v = model.values({"base.EI_Nm2": SPEC.EI_Nm2, "base.t_entry_s": PASSAGE.lead_s})
    keys = [k for k in KEYS if k in v]
    lo = np.array([0.8 * v[k] if k == "base.EI_Nm2" else v[k] - 1.0 for k in keys])
    hi = np.array([1.2 * v[k] if k == "base.EI_Nm2" else v[k] + 1.0 for k in keys])
    lo[keys.index("base.offset_m")], hi[keys.index("base.offset_m")] = -1e-4, 1e-4
    if "bridge_damping.zeta" in keys:
        lo[-1], hi[-1] = 0.0, 0.1
    space = ParameterSpace(tuple(keys), lo, hi, ("",) * len(keys))

    def assign(x):
        return [{**v, **space.as_dict(x)}]

    fun = fit._Residual([model], [rec], space, assign, [noise_model(rec.w_m[rec.quiet])])
    x = space.to_unit(np.array([v[k] for k in keys]))
    return fun, x, keys


def forward(fun, x):
    r0 = fun(x)
    cols = []
    for j in range(x.size):
        xj = x.copy()
        xj[j] += fit.DIFF_STEP
        cols.append((fun(xj) - r0) / fit.DIFF_STEP)
    return np.column_stack(cols)


def test_the_free_columns_are_the_differenced_ones_and_cost_no_simulation(monkeypatch):
    fun, x, keys = residual()
    reference = forward(fun, x)
    calls = []
    simulate = fun.simulate
    monkeypatch.setattr(fun, "simulate", lambda xu: calls.append(1) or simulate(xu))
    fun(x)
    calls.clear()
    jac = fun.jacobian(x)
    assert len(calls) == len(keys) - 2  # EI and zeta; the entry and the baseline are free
    for j, key in enumerate(keys):
        # the entry's column is a central difference in time: relative error (2 pi f dt)^2 / 6,
        # 4e-4 for the first mode at 1 kHz, beside the forward difference's own first-order
        # error (its step is 0.2 ms); measured 2.8e-3
        rel = np.linalg.norm(jac[:, j] - reference[:, j]) / np.linalg.norm(reference[:, j])
        assert rel < {"base.t_entry_s": 5e-3}.get(key, 1e-9), key


@dataclass(frozen=True)
class Gain(Effect):
    name = "test_gain_for_free_columns"
    category = "measurement"

    def output(self, t_s, w_m, p):
        return 1.1 * w_m


def test_an_output_hook_that_is_not_additive_differences_every_column():
    fun, _, _ = residual()
    assert fit._shifts_with_entry(fun.models[0])
    model = fun.models[0]
    model.effects = [*model.effects, Gain]
    assert not fit._shifts_with_entry(model)


@pytest.mark.parametrize("key", ["base.offset_m", "base.t_entry_s"])
def test_the_free_columns_weigh_missing_samples_as_the_misfit(key):
    fun, _, _ = residual()
    rec = fun.records[0]
    gap = rec.w_m.copy()
    gap[100:120] = np.nan
    col = fit._free_column(key, np.zeros_like(gap), rec.with_w(gap))
    assert np.isnan(col[100:120]).all() and np.isfinite(col[:100]).all()
