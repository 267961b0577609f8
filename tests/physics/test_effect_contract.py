"""Every registered effect keeps the contract (pipeline/physics/effects/contract.py)."""

import pytest

from pipeline.physics import paper
from pipeline.physics.effects import registered_effects
from pipeline.physics.effects.contract import check_effect


@pytest.mark.parametrize("cls", registered_effects(), ids=lambda c: c.name)
def test_effect_keeps_the_contract(cls):
    assert check_effect(cls, paper.paper_case()) == []


def test_the_contract_catches_a_broken_effect():
    from dataclasses import dataclass

    from pipeline.physics.effects import Effect, Param

    @dataclass(frozen=True)
    class Lazy(Effect):
        name = "lazy_test_effect"
        category = "load"
        params = (Param("factor", "1", 1.5, (1.0, 2.0), 1.0, "does nothing"),)

        def loads(self, case, p):
            return case.with_(
                forces=case.forces.scaled(1.01)
            )  # not neutral, and ignores its parameter

    problems = check_effect(Lazy, paper.paper_case())
    assert any("not a no-op" in x for x in problems)
    assert any("changes nothing" in x for x in problems)
