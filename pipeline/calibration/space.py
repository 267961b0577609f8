"""The parameter space of a calibration: one declaration (each effect's ``Param``) feeds the
validation, the optimiser's bounds and the SALib problem."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.physics.model import Model


@dataclass(frozen=True)
class ParameterSpace:
    """Named, bounded parameters searched over, scaled to the unit cube.

    Parameters
    ----------
    keys : tuple of str
        ``"effect.param"`` / ``"base.NAME"`` keys.
    lower, upper : numpy.ndarray
        Bounds in SI units.
    units : tuple of str
        Unit of each parameter.
    """

    keys: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    units: tuple[str, ...]

    @classmethod
    def from_model(
        cls,
        model: Model,
        keys: Sequence[str] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None,
    ) -> ParameterSpace:
        """The space of ``keys`` (the model's ``fit = true`` parameters by default), with the
        declared bounds unless ``bounds`` narrows or moves them."""
        params = {p.key: p for p in model.parameters}
        keys = list(keys) if keys is not None else [k for k, p in params.items() if p.fit]
        unknown = sorted(set(keys) - set(params))
        if unknown:
            raise KeyError(f"unknown parameter(s) {unknown}; the model has {sorted(params)}")
        over = dict(bounds or {})
        extra = sorted(set(over) - set(keys))
        if extra:
            raise KeyError(f"bounds given for {extra}, which are not searched ({keys})")
        lo, hi = [], []
        for k in keys:
            a, b = over.get(k, params[k].bounds)
            if not (np.isfinite(a) and np.isfinite(b) and a < b):
                raise ValueError(
                    f"parameter {k!r}: bounds must be finite with lower < upper, got {(a, b)}"
                )
            lo.append(a)
            hi.append(b)
        return cls(
            tuple(keys),
            np.array(lo, float),
            np.array(hi, float),
            tuple(params[k].unit for k in keys),
        )

    @property
    def dim(self) -> int:
        """Number of parameters."""
        return len(self.keys)

    @property
    def width(self) -> np.ndarray:
        """``upper - lower``."""
        return self.upper - self.lower

    def from_unit(self, x: np.ndarray) -> np.ndarray:
        """Unit-cube coordinates to parameter values."""
        return self.lower + np.asarray(x, float) * self.width

    def to_unit(self, values: np.ndarray) -> np.ndarray:
        """Parameter values to unit-cube coordinates."""
        return (np.asarray(values, float) - self.lower) / self.width

    def as_dict(self, values: np.ndarray) -> dict[str, float]:
        """``{key: value}`` for a parameter vector."""
        return {k: float(v) for k, v in zip(self.keys, values, strict=True)}

    def salib_problem(self) -> dict:
        """The SALib problem dictionary (``num_vars``, ``names``, ``bounds``)."""
        return {
            "num_vars": self.dim,
            "names": list(self.keys),
            "bounds": [[float(a), float(b)] for a, b in zip(self.lower, self.upper, strict=True)],
        }
