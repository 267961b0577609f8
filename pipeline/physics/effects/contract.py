"""The contract every effect keeps, built-in or a user's (docs/design.md, adding an effect).

1. Its declared bounds hold its default (and its neutral value, unless that is infinite).
2. At the neutral value it is a no-op: the response equals the model's without it.
3. Mass and stiffness stay symmetric with it at its default (damping too, unless it is
   time-varying, whose path does not assemble one).
4. Each parameter moves the response: from the default to a point inside the bounds the record
   changes by more than round-off.
5. The response is finite (no NaN or inf) at its defaults and inside its bounds.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.physics.effects.base import Effect
from pipeline.physics.model import BridgeCase, Model

#: A change of the record below this fraction of its peak is round-off.
ROUND_OFF = 1e-9


def _record(model: Model, values: dict[str, float], t: np.ndarray) -> np.ndarray:
    return model.simulate(t, {"base.t_entry_s": 0.1, **values})[0]


def check_effect(cls: type[Effect], case: BridgeCase, *, dx_m: float = 0.5) -> list[str]:
    """Problems with ``cls`` on ``case`` (an empty list when it keeps the contract)."""
    problems = []
    t = np.arange(0.0, 2.5, 2e-3)
    base = Model(case, [], dx_m=dx_m)
    model = Model(case, [cls], dx_m=dx_m)
    w0 = _record(base, {}, t)
    peak = float(np.abs(w0).max())
    w_default = _record(model, {}, t)
    if not np.isfinite(w_default).all():
        return [f"{cls.name}: the response with it at its defaults is not finite (NaN or inf)"]
    for p in cls.params:
        lo, hi = p.bounds
        if not lo <= p.default <= hi:
            problems.append(f"{cls.name}.{p.name}: default {p.default} outside [{lo}, {hi}]")
        if math.isfinite(p.neutral) and not lo <= p.neutral <= hi:
            problems.append(f"{cls.name}.{p.name}: neutral {p.neutral} outside [{lo}, {hi}]")
    neutral = {f"{cls.name}.{p.name}": p.neutral for p in cls.params}
    if cls.params:
        w_neutral = _record(model, neutral, t)
        gap = float(np.abs(w_neutral - w0).max())
        if not gap <= 1e-6 * peak:  # NaN is not a no-op
            problems.append(
                f"{cls.name}: not a no-op at its neutral values {neutral}: the record moves by "
                f"{gap / peak:.2g} of its peak"
            )
    if not cls.time_varying:
        system = model.system()
        for name in ("M", "C", "K"):
            a = getattr(system, name)
            if np.abs(a - a.T).max() > 1e-12 * max(np.abs(a).max(), 1e-300):
                problems.append(f"{cls.name}: the assembled {name} matrix is not symmetric")
    for p in cls.params:
        key = f"{cls.name}.{p.name}"
        lo, hi = p.bounds
        far = hi if (hi - p.default) >= (p.default - lo) else lo
        moved = _record(model, {key: 0.5 * (p.default + far)}, t)
        if not np.isfinite(moved).all():
            problems.append(f"{key}: at {0.5 * (p.default + far)} the response is not finite")
        elif float(np.abs(moved - w_default).max()) <= ROUND_OFF * peak:
            problems.append(f"{key}: moving it from {p.default} towards {far} changes nothing")
    if not cls.params and float(np.abs(w_default - w0).max()) <= ROUND_OFF * peak:
        problems.append(f"{cls.name}: adding it changes nothing")
    return problems
