"""Variance-based (Sobol) sensitivity of passage outputs to model parameters.

Saltelli's scheme draws ``N (2 D + 2)`` parameter sets over the bounds of a
:class:`~pipeline.calibration.space.ParameterSpace` (SALib's scrambled Sobol sequence, seeded);
each set is one exact simulation; SALib's estimators give the first-order and total indices
``S1`` and ``ST`` with bootstrap confidence intervals (Saltelli et al., *Global Sensitivity
Analysis: The Primer*, 2008, ch. 4; Saltelli et al. 2010, Comput. Phys. Commun. 181, 259).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample

from pipeline.calibration.objectives import cosine_eq19
from pipeline.calibration.parallel import map_rows
from pipeline.calibration.space import ParameterSpace
from pipeline.physics.model import Model


@dataclass(frozen=True)
class Peak:
    """Largest absolute deflection of the first output (m)."""

    def __call__(self, w_m: np.ndarray) -> float:
        return float(np.nanmax(np.abs(w_m)))


@dataclass(frozen=True)
class Correlation:
    """Eq. 19 cosine of the first output against a reference record on the same time axis."""

    reference_m: np.ndarray

    def __call__(self, w_m: np.ndarray) -> float:
        return cosine_eq19(self.reference_m, w_m)


@dataclass(frozen=True)
class Misfit:
    """Sum of squared residuals to a record in units of its noise variance, scaled to the
    effective number of independent samples (a chi-square)."""

    record_m: np.ndarray
    noise_std_m: float
    n_eff_ratio: float = 1.0

    def __call__(self, w_m: np.ndarray) -> float:
        r = (w_m - self.record_m)[np.isfinite(self.record_m)] / self.noise_std_m
        return float(r @ r * self.n_eff_ratio)


@dataclass
class SobolResult:
    """Sobol indices per output: ``indices[output][key] = {S1, S1_conf, ST, ST_conf}``."""

    keys: tuple[str, ...]
    n: int
    runs: int
    indices: dict[str, dict[str, dict[str, float]]]
    samples: np.ndarray
    outputs: np.ndarray

    def as_json(self) -> dict[str, dict[str, dict[str, float]]]:
        """The ``outputs`` object of ``ballast sensitivity --json``."""
        return self.indices


def _evaluate(
    row: np.ndarray,
    *,
    model: Model,
    t_s: np.ndarray,
    keys: tuple[str, ...],
    fixed: Mapping[str, float],
    outputs: tuple[Callable[[np.ndarray], float], ...],
) -> np.ndarray:
    w = model.simulate(t_s, {**fixed, **dict(zip(keys, row, strict=True))})[0]
    return np.array([f(w) for f in outputs])


def sobol_indices(
    model: Model,
    space: ParameterSpace,
    t_s: np.ndarray,
    outputs: Mapping[str, Callable[[np.ndarray], float]],
    *,
    n: int = 1024,
    seed: int = 0,
    fixed: Mapping[str, float] | None = None,
    workers: int | None = 1,
    progress: Callable[[int], None] | None = None,
    num_resamples: int = 200,
    mapper: Callable[[Callable[[np.ndarray], np.ndarray], np.ndarray], np.ndarray] | None = None,
) -> SobolResult:
    """Sobol S1 and ST of scalar outputs of a simulated record.

    Parameters
    ----------
    model : Model
        The model; a truncated one (``Model.with_truncation(FAST)``) is the usual choice.
    space : ParameterSpace
        Parameters varied and their ranges.
    t_s : numpy.ndarray
        Record time axis (s).
    outputs : mapping of str to callable
        Named functions of the first output's deflection record (m) (:class:`Peak`,
        :class:`Correlation`, :class:`Misfit`).
    n : int
        Saltelli base sample size, a power of 2 (``n (2 D + 2)`` runs).
    seed : int
        Seed of the scrambled sequence and of the bootstrap.
    fixed : mapping, optional
        Values of the parameters not varied.
    workers : int, optional
        Processes to run on (``None``: every CPU).
    progress : callable, optional
        Called with the number of runs done.
    num_resamples : int
        Bootstrap resamples for the 95 % confidence intervals.
    mapper : callable, optional
        ``mapper(func, rows)`` returns ``[func(r) for r in rows]`` as an array, run where it
        likes (the flows spread chunks of rows over tasks); default: ``workers`` processes.
    """
    if n < 2 or n & (n - 1):
        raise ValueError(f"n must be a power of 2 >= 2 (Saltelli's scheme), got {n}")
    problem = space.salib_problem()
    x = sobol_sample.sample(problem, n, calc_second_order=True, scramble=True, seed=seed)
    func = functools.partial(
        _evaluate,
        model=model,
        t_s=np.asarray(t_s, float),
        keys=space.keys,
        fixed=dict(fixed or {}),
        outputs=tuple(outputs.values()),
    )
    if mapper is not None:
        y = np.asarray(mapper(func, x))
    else:
        y = map_rows(func, x, workers=workers, progress=progress)
    indices: dict[str, dict[str, dict[str, float]]] = {}
    for j, name in enumerate(outputs):
        col = y[:, j]
        if np.ptp(col) == 0:
            zero = {"S1": 0.0, "S1_conf": 0.0, "ST": 0.0, "ST_conf": 0.0}
            indices[name] = {k: dict(zero) for k in space.keys}
            continue
        res = sobol_analyze.analyze(
            problem,
            col,
            calc_second_order=True,
            num_resamples=num_resamples,
            conf_level=0.95,
            seed=seed + 1,  # SALib takes a seed of 0 for "unseeded" (``if seed:``)
        )
        indices[name] = {
            k: {q: float(res[q][i]) for q in ("S1", "S1_conf", "ST", "ST_conf")}
            for i, k in enumerate(space.keys)
        }
    return SobolResult(space.keys, n, len(x), indices, x, y)
