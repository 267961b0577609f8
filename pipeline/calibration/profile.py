"""A profile scan for a parameter in which the misfit is multimodal.

A speed error shifts the train's tail by ``(train length + span) / v`` times the error: past
a fraction of a vehicle's passage the misfit has another minimum, and a local search from the
manifest's speed (or a differential evolution that converges early) ends in the wrong one.  The
scan walks a grid of the parameter over its bounds, outwards from its start value, and at each
point re-fits the other free parameters by least squares from the previous point's solution
(continuation keeps the entry time tracking the speed); the best point starts the real fit.
A parameter declares its grid step in :attr:`pipeline.physics.effects.Param.profile_step`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pipeline.calibration.fit import (
    _decimated,
    _least_squares,
    _Residual,
    _start_and_space,
)
from pipeline.physics.model import FAST, Model
from pipeline.signal.passage import PassageRecord

#: Sample rate (Hz) of the record the scan fits: the misfit's basins are set by the train's
#: quasi-static passage, tenths of a second wide.
PROFILE_FS_HZ = 100.0
#: Least-squares evaluations per grid point (from the neighbour's solution).
PROFILE_NFEV = 30


def profile_start(
    model: Model,
    record: PassageRecord,
    key: str,
    step: float,
    start_values: Mapping[str, float],
    t_entry_window_s: float = 1.0,
) -> dict[str, float]:
    """Values of the best point of a scan of ``key`` on a grid of ``step`` over its bounds.

    Parameters
    ----------
    model : Model
        The model; ``key`` is one of its fitted parameters.
    record : PassageRecord
        The passage.
    key : str
        The scanned parameter (``"effect.param"``).
    step : float
        Grid step, in the parameter's unit.
    start_values : mapping
        Where the scan starts (the parent's optimum, the new effect at neutral).
    t_entry_window_s : float
        Search window of the entry time around the detected entry (s).

    Returns
    -------
    dict
        Every parameter's value at the best grid point (the others re-fitted there).
    """
    start, full = _start_and_space(model, record, None, t_entry_window_s)
    start.update({k: float(v) for k, v in start_values.items() if k in start})
    j = full.keys.index(key)
    others = [k for k in full.keys if k != key]
    space = type(full)(
        tuple(others),
        np.delete(full.lower, j),
        np.delete(full.upper, j),
        tuple(u for i, u in enumerate(full.units) if i != j),
    )
    fast = model.with_truncation(FAST)
    coarse = _decimated(record, PROFILE_FS_HZ)
    x_start = space.to_unit([start[k] for k in others])
    best = (np.inf, dict(start))
    for grid in _outward_grid(full.lower[j], full.upper[j], start[key], step):
        x = x_start
        for g in grid:
            fun = _Residual([fast], [coarse], space, _assign(start, space, key, g))
            res = _least_squares(fun, x, max_nfev=PROFILE_NFEV)
            x = res.x
            if res.cost < best[0]:
                best = (res.cost, {**start, **space.as_dict(space.from_unit(x)), key: g})
    return best[1]


def _assign(start: dict[str, float], space, key: str, value: float):
    def assign(x: np.ndarray) -> list[dict[str, float]]:
        return [{**start, **space.as_dict(x), key: value}]

    return assign


def _outward_grid(lo: float, hi: float, x0: float, step: float) -> list[np.ndarray]:
    """Two walks from ``x0``: up to ``hi`` and down to ``lo`` (each including ``x0``)."""
    up = np.arange(x0, hi + 0.5 * step, step)
    down = np.arange(x0, lo - 0.5 * step, -step)
    return [np.clip(up, lo, hi), np.clip(down, lo, hi)[1:]]
