"""Calibration of a model version against one passage record (a first cut: bounded nonlinear
least squares from a deterministic start; the global search and joint fits come next).

The fit minimises the sum of squared residuals (the Gaussian likelihood of white laser noise);
the paper's Eq. 25 error and Eq. 19 cosine are reported.  Parameter standard deviations come from
the Jacobian at the optimum, ``s^2 (J^T J)^-1``, inflated by ``N / N_eff`` for a residual whose
lag-one autocorrelation ``rho`` makes neighbouring samples share information
(``N_eff = N (1 - rho) / (1 + rho)``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from pipeline.calibration.objectives import cosine_eq19, error_eq25, noise_floor
from pipeline.physics.model import Model
from pipeline.signal.passage import PassageRecord


@dataclass
class Calibration:
    """A calibrated model: values and standard deviations by key, and the error measures."""

    values: dict[str, float]
    std: dict[str, float]
    fitted: list[str]
    error: float
    correlation: float
    noise_floor: float
    simulated_m: np.ndarray
    n_eff: float
    nfev: int

    def params_json(self) -> dict[str, dict[str, float]]:
        """``{"effect.param": {value, std}}`` (ARCHITECTURE.md section 7)."""
        return {
            k: {"value": v, "std": self.std.get(k, float("nan"))} for k, v in self.values.items()
        }


def calibrate(
    model: Model,
    record: PassageRecord,
    *,
    fit: Sequence[str] | None = None,
    t_entry_window_s: float = 1.0,
) -> Calibration:
    """Fit a model's free parameters to a passage record.

    Parameters
    ----------
    model : Model
        The model version; its ``fit = true`` parameters are fitted unless ``fit`` names them.
    record : PassageRecord
        The measured bending deflection.
    fit : sequence of str, optional
        Keys to fit (``"effect.param"``, ``"base.NAME"``).
    t_entry_window_s : float
        ``base.t_entry_s`` is searched within this distance of the detected entry (s).
    """
    params = {p.key: p for p in model.parameters}
    keys = list(fit) if fit is not None else [k for k, p in params.items() if p.fit]
    unknown = sorted(set(keys) - set(params))
    if unknown:
        raise KeyError(f"unknown parameter(s) {unknown}; the model has {sorted(params)}")
    guess = record.entry_guess_s()
    # the first force reaches midspan's influence within a few tenths of a second of entry
    start = {k: params[k].value for k in params}
    start["base.t_entry_s"] = guess - 0.15
    lo = np.array([params[k].bounds[0] for k in keys], float)
    hi = np.array([params[k].bounds[1] for k in keys], float)
    if "base.t_entry_s" in keys:
        i = keys.index("base.t_entry_s")
        lo[i], hi[i] = guess - t_entry_window_s, guess + t_entry_window_s
    x0 = np.clip(np.array([start[k] for k in keys], float), lo, hi)
    span = np.where(hi > lo, hi - lo, 1.0)
    w = record.w_m
    ok = np.isfinite(w)

    def simulate(x_unit: np.ndarray) -> np.ndarray:
        values = {**start, **dict(zip(keys, lo + x_unit * span, strict=True))}
        return model.simulate(record.t_s, values)[0]

    def residual(x_unit: np.ndarray) -> np.ndarray:
        return (simulate(x_unit) - w)[ok] / record.noise_std_m

    res = scipy.optimize.least_squares(
        residual,
        (x0 - lo) / span,
        bounds=(0.0, 1.0),
        x_scale="jac",
        diff_step=1e-4,
        xtol=1e-10,
        ftol=1e-10,
    )
    best = lo + res.x * span
    values = {**start, **dict(zip(keys, best, strict=True))}
    sim = simulate(res.x)
    r = (sim - w)[ok]
    n = r.size
    rho = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if n > 2 else 0.0
    n_eff = n * (1 - rho) / (1 + rho) if rho > 0 else float(n)
    s2 = float(r @ r) / max(n - len(keys), 1)
    jac = res.jac * record.noise_std_m / span  # d residual_m / d parameter
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2 * n / n_eff
        std = {k: float(np.sqrt(cov[j, j])) for j, k in enumerate(keys)}
    except np.linalg.LinAlgError:
        std = {k: float("inf") for k in keys}
    return Calibration(
        values,
        std,
        keys,
        error_eq25(w, sim),
        cosine_eq19(w, sim),
        noise_floor(w, record.noise_std_m),
        sim,
        n_eff,
        res.nfev,
    )
