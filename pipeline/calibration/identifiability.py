"""Does the record constrain a parameter?  Two views that must agree.

* Curvature: the calibration's standard deviation.  The data constrains a parameter when its
  ``+- 3 sigma`` interval covers less than half of the declared range.
* Sobol: total index ``ST`` of the misfit chi-square (:class:`~pipeline.calibration.sensitivity.
  Misfit`) over a box around the optimum, ``+- 3`` conditional standard deviations (the spread
  with the others held fixed) clipped to the bounds for every parameter, the whole range for an
  unconstrained one.  Inside that box each constrained parameter moves the chi-square by up to
  about 9 (three standard deviations), so a parameter with ``ST >= 0.01`` moves the fit by a
  detectable amount; one below does not, even across its whole range, which the curvature (a
  local, linear view) cannot tell.

A parameter is ``identifiable`` only when both say the data constrains it, ``non-identifiable``
otherwise; the reason names the view that failed.  The two disagree for a parameter the data
bounds on one side only (the ballast stiffness: a soft layer is excluded, any stiff one fits:
the Sobol view sees the excluded end, the curvature the flat rest) and for one pressed against
a bound, where the local curvature means little.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pipeline.calibration.sensitivity import Misfit, sobol_indices
from pipeline.calibration.space import ParameterSpace
from pipeline.physics.model import Model
from pipeline.signal.passage import PassageRecord

#: Largest +- 3 sigma interval, as a fraction of the declared range, of a constrained parameter.
CURVATURE_FRACTION = 0.5
#: Smallest total Sobol index of the misfit of an influential parameter.
SOBOL_ST_MIN = 0.01


@dataclass(frozen=True)
class Verdict:
    """One parameter's identifiability: the verdict, its two views and the reason."""

    verdict: str
    identifiable: bool
    std_fraction: float
    sobol_ST: float
    sobol_ST_conf: float
    reason: str


def verdict(key: str, std: float, width: float, st: float, st_conf: float) -> Verdict:
    """Combine the two views of one parameter (see the module docstring)."""
    fraction = 6.0 * std / width if np.isfinite(std) else float("inf")
    by_curvature = fraction < CURVATURE_FRACTION
    by_sobol = st >= SOBOL_ST_MIN
    views = (
        f"+-3 sigma spans {fraction:.2g} of the range (constrained below {CURVATURE_FRACTION}); "
        f"misfit ST {st:.3g} +- {st_conf:.2g} (influential from {SOBOL_ST_MIN})"
    )
    if by_curvature and by_sobol:
        return Verdict("identifiable", True, fraction, st, st_conf, f"{key}: {views}")
    if by_sobol:
        why = "the data moves the fit but does not pin the value"
    elif by_curvature:
        why = "locally curved, but the fit barely changes across the range"
    else:
        why = "the data does not constrain it"
    return Verdict("non-identifiable", False, fraction, st, st_conf, f"{key}: {why}: {views}")


def identifiability(
    model: Model,
    record: PassageRecord,
    space: ParameterSpace,
    values: Mapping[str, float],
    std: Mapping[str, float],
    conditional_std: Mapping[str, float],
    *,
    n: int = 32,
    seed: int = 0,
    workers: int | None = 1,
) -> dict[str, Verdict]:
    """Verdicts for every parameter of ``space`` at a calibrated optimum."""
    best = np.array([values[k] for k in space.keys])
    sd = np.array([std[k] for k in space.keys])
    cond = np.array([conditional_std[k] for k in space.keys])
    half = np.where(np.isfinite(cond), 3.0 * cond, np.inf)
    lo = np.maximum(space.lower, best - half)
    hi = np.minimum(space.upper, best + half)
    tiny = hi - lo <= 1e-12 * np.maximum(np.abs(best), 1e-300)
    lo = np.where(tiny, best * (1 - 1e-9) - 1e-300, lo)
    hi = np.where(tiny, best * (1 + 1e-9) + 1e-300, hi)
    box = ParameterSpace(space.keys, lo, hi, space.units)
    ok = np.isfinite(record.w_m)
    resid = model.simulate(record.t_s, dict(values))[0] - record.w_m
    r = resid[ok]
    rho = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if r.size > 2 else 0.0
    ratio = (1 - rho) / (1 + rho) if rho > 0 else 1.0
    result = sobol_indices(
        model,
        box,
        record.t_s,
        {"misfit": Misfit(record.w_m, record.noise_std_m, ratio)},
        n=n,
        seed=seed,
        fixed=dict(values),
        workers=workers,
    )
    st = result.indices["misfit"]
    return {
        k: verdict(k, float(sd[i]), float(space.width[i]), st[k]["ST"], st[k]["ST_conf"])
        for i, k in enumerate(space.keys)
    }
