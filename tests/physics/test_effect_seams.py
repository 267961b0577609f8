"""An effect with a load of its own kind, written outside the package: one class, handed to
the model (or registered), and the solvers carry it without a change to pipeline/physics
(docs/design.md, "Adding an effect")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.physics import paper
from pipeline.physics.effects import Effect, LoadCase, Param
from pipeline.physics.model import Model
from pipeline.physics.trains import Forces


@dataclass(frozen=True)
class TrailingWagonLoad(Effect):
    """A toy: one extra force trailing the train by 10 m (a wagon the manifest forgot)."""

    name = "trailing_wagon_test"
    category = "load"
    params = (Param("load_N", "N", 1e5, (0.0, 1e6), 0.0, "the trailing force"),)

    def loads(self, case: LoadCase, p) -> LoadCase:
        f = case.forces
        tail = f.offsets_m.max() + 10.0
        return case.with_(
            forces=Forces(np.append(f.offsets_m, tail), np.append(f.loads_N, p["load_N"]))
        )


def test_an_outside_effect_adds_a_load_of_its_own():
    case = paper.paper_case()
    model = Model(case, ["bridge_damping", TrailingWagonLoad])
    t = np.arange(0.0, 6.0, 2e-3)
    base = Model(case, ["bridge_damping"])
    w0 = base.simulate(t)
    key = "trailing_wagon_test.load_N"
    w1 = model.simulate(t, {key: 1e5})
    w2 = model.simulate(t, {key: 2e5})
    assert (
        len(model.load_case({key: 1e5}).forces.loads_N) == len(base.load_case().forces.loads_N) + 1
    )
    # the response is linear in the extra load and the neutral value changes nothing
    np.testing.assert_allclose(model.simulate(t, {key: 0.0}), w0, rtol=0, atol=1e-15)
    assert np.abs(w1 - w0).max() > 1e-5
    np.testing.assert_allclose(w2 - w0, 2 * (w1 - w0), rtol=0, atol=1e-12)
    # it shows only once the train's tail is on the span: before that the records agree
    tail_on = (case.train.lumped().length_m + 10.0) / case.speed_m_s
    before = (t - model.values()["base.t_entry_s"]) < tail_on
    assert np.abs((w1 - w0)[:, before]).max() < 1e-12


def test_implied_effects_come_from_the_train():
    case = paper.paper_case()
    nominal = type(case.train)(case.train.vehicles, weights_known=False, name="nominal")
    model = Model(type(case)(**{**vars(case), "train": nominal}))
    assert [c.name for c in model.effects] == ["load_scale"]
    assert any("weights_known = false" in n for n in model.notes)
