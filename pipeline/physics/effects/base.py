"""Effects: small frozen classes, registered by name, with declared parameters.

One declaration (:class:`Param`) feeds validation of model files, the optimiser's bounds and
the SALib problem.  An effect changes the model through hooks, each a no-op by default:

* :meth:`Effect.structure` returns a changed :class:`~pipeline.physics.assembly.StructureSpec`;
* :meth:`Effect.system` adds to the assembled M, C, K (for user effects that need raw matrices);
* :meth:`Effect.loads` returns a changed :class:`LoadCase`;
* :meth:`Effect.output` changes the simulated deflection record.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from pipeline.physics.assembly import StructureSpec, System
from pipeline.physics.moving_mass import Riders
from pipeline.physics.trains import Forces, Train

CATEGORIES = ("structure", "load", "measurement")


class EffectError(ValueError):
    """An effect or a parameter value that cannot be used; the message names it."""


@dataclass(frozen=True)
class ParamSetting:
    """A parameter's value, whether it is fitted, and its bounds."""

    value: float
    fit: bool
    bounds: tuple[float, float]


@dataclass(frozen=True)
class Param:
    """A declared parameter.

    Parameters
    ----------
    name : str
        Name with its SI unit as suffix (``compliance_m_N``), or a dimensionless name.
    unit : str
        SI unit (``"1"`` for dimensionless).
    default : float
        Starting value of a fit and value when a model file leaves it out.
    bounds : tuple of float
        Admissible range ``(low, high)``; a model file may narrow it.
    neutral : float
        Value at which the effect vanishes (may be ``inf``, e.g. a rigid layer).
    description : str
        One line for ``ballast effects``.
    profile_step : float
        When positive, the misfit is multimodal in this parameter with basins about this wide
        (in its unit): a refit far from the noise scans it on a grid of this step
        (:mod:`pipeline.calibration.profile`) before its local search.
    """

    name: str
    unit: str
    default: float
    bounds: tuple[float, float]
    neutral: float
    description: str = ""
    profile_step: float = 0.0

    def __post_init__(self) -> None:
        lo, hi = self.bounds
        if not lo <= self.default <= hi:
            raise EffectError(
                f"parameter {self.name!r}: default {self.default!r} outside bounds [{lo}, {hi}]"
            )
        if not (lo <= self.neutral <= hi or math.isinf(self.neutral)):
            raise EffectError(
                f"parameter {self.name!r}: neutral {self.neutral!r} outside bounds [{lo}, {hi}]"
            )

    def setting(
        self,
        where: str,
        value: float | None = None,
        fit: bool | None = None,
        bounds: tuple[float, float] | None = None,
        fit_default: bool = True,
    ) -> ParamSetting:
        """A checked setting; what is ``None`` takes the declared default.

        Raises
        ------
        EffectError
            When the bounds leave the declared range or the value leaves the bounds; the
            message names ``where``, the allowed range and what it got.
        """
        lo, hi = self.bounds if bounds is None else bounds
        if not (self.bounds[0] <= lo <= hi <= self.bounds[1]):
            raise EffectError(
                f"{where}.bounds: must lie within [{self.bounds[0]}, {self.bounds[1]}] "
                f"{self.unit} with low <= high; got [{lo}, {hi}]"
            )
        v = self.default if value is None else value
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise EffectError(f"{where}: expected a number in [{lo}, {hi}] {self.unit}; got {v!r}")
        if not lo <= v <= hi:
            hint = " (the default: give a value inside the bounds)" if value is None else ""
            raise EffectError(
                f"{where}: must be in the range [{lo}, {hi}] {self.unit}; got {v!r}{hint}"
            )
        return ParamSetting(float(v), fit_default if fit is None else fit, (float(lo), float(hi)))


@dataclass(frozen=True)
class LoadCase:
    """How the train loads the track: the moving forces, how fast, how they reach the deck and
    what moves with them.  Effects change it through their ``loads`` hook, in the model's order
    (pipeline/physics/effects/library.py); the solvers read only these fields, so an effect with
    a new kind of load (an extra moving force, a load pattern of its own) changes ``forces`` in
    its own module.

    Parameters
    ----------
    train : Train
        The train from the manifest.
    speed_m_s : float
        Speed (m/s).
    forces : Forces
        The moving forces: offsets behind the train's front (m) and magnitudes (N); the paper's
        lumped junction forces to begin with (:meth:`of`).
    spread_m : float
        Width over which each force is spread along the deck (m).
    riders : Riders
        What moves with the forces (:class:`pipeline.physics.moving_mass.Riders`); none by
        default.
    """

    train: Train
    speed_m_s: float
    forces: Forces
    spread_m: float = 0.0
    riders: Riders = field(default_factory=Riders)

    @classmethod
    def of(cls, train: Train, speed_m_s: float) -> LoadCase:
        """The base model's load case: the train's lumped junction forces at ``speed_m_s``."""
        return cls(train, speed_m_s, train.lumped())

    def with_(self, **changes: object) -> LoadCase:
        """A copy with the given fields changed."""
        return replace(self, **changes)


@dataclass(frozen=True)
class Effect:
    """Base class of every effect; subclasses declare the class variables and hooks."""

    name: ClassVar[str]
    category: ClassVar[str]
    params: ClassVar[tuple[Param, ...]] = ()
    summary: ClassVar[str] = ""
    signature: ClassVar[str] = ""
    requires: ClassVar[tuple[str, ...]] = ()
    time_varying: ClassVar[bool] = False
    #: True for the library's own effects (pipeline/physics/effects/library.py); a user's
    #: effect must keep the contract (:mod:`pipeline.physics.effects.contract`) before the
    #: diagnosis scans it
    builtin: ClassVar[bool] = False
    #: effects this one cannot be combined with in a model (either side may declare it)
    conflicts: ClassVar[tuple[str, ...]] = ()
    #: True when :meth:`output` adds to the deflections a function of the time from the
    #: train's entry alone (a drift): the fit then differentiates the response with respect to
    #: the baseline and the entry time without simulating (pipeline/calibration/fit.py)
    additive_output: ClassVar[bool] = False

    def structure(self, spec: StructureSpec, p: Mapping[str, float]) -> StructureSpec:
        """Change the structure spec (default: unchanged)."""
        return spec

    def system(self, system: System, p: Mapping[str, float]) -> System:
        """Add to the assembled matrices (default: unchanged)."""
        return system

    def loads(self, case: LoadCase, p: Mapping[str, float]) -> LoadCase:
        """Change the load case (default: unchanged)."""
        return case

    def output(self, t_s: np.ndarray, w_m: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
        """Change the simulated deflections ``(n_out, T)`` at times ``t_s`` from the train's
        entry (default: unchanged)."""
        return w_m

    @classmethod
    def param(cls, name: str) -> Param:
        """The declared parameter ``name``."""
        for p in cls.params:
            if p.name == name:
                return p
        raise EffectError(
            f"effect {cls.name!r} has no parameter {name!r}; "
            f"its parameters: {[p.name for p in cls.params] or 'none'}"
        )

    @classmethod
    def defaults(cls) -> dict[str, float]:
        """Every parameter at its default."""
        return {p.name: p.default for p in cls.params}

    @classmethod
    def neutrals(cls) -> dict[str, float]:
        """Every parameter at its neutral value."""
        return {p.name: p.neutral for p in cls.params}

    @classmethod
    def describe(cls) -> dict[str, object]:
        """A JSON-ready description (``ballast effects --json``)."""
        return {
            "name": cls.name,
            "category": cls.category,
            "summary": cls.summary,
            "signature": cls.signature,
            "time_varying": cls.time_varying,
            "conflicts": list(cls.conflicts),
            "params": [
                {
                    "name": p.name,
                    "unit": p.unit,
                    "default": p.default,
                    "neutral": p.neutral if math.isfinite(p.neutral) else None,
                    "neutral_is_infinite": not math.isfinite(p.neutral),
                    "bounds": list(p.bounds),
                    "description": p.description,
                }
                for p in cls.params
            ],
        }


_REGISTRY: dict[str, type[Effect]] = {}


def register(cls: type[Effect]) -> type[Effect]:
    """Class decorator: register an effect under its ``name`` (checked for a sound declaration)."""
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name.isidentifier():
        raise EffectError(f"{cls.__qualname__}: name must be an identifier, got {name!r}")
    if getattr(cls, "category", None) not in CATEGORIES:
        raise EffectError(
            f"effect {name!r}: category must be one of {list(CATEGORIES)}, "
            f"got {getattr(cls, 'category', None)!r}"
        )
    names = [p.name for p in cls.params]
    if len(set(names)) != len(names):
        raise EffectError(f"effect {name!r}: duplicate parameter names {names}")
    existing = _REGISTRY.get(name)
    if existing is not None and existing is not cls:
        raise EffectError(
            f"effect {name!r} is already registered by "
            f"{existing.__module__}.{existing.__qualname__}"
        )
    _REGISTRY[name] = cls
    return cls


def get_effect(name: str) -> type[Effect]:
    """The registered effect ``name``; the error lists the known names."""
    _load_entry_points()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise EffectError(
            f"unknown effect {name!r}; registered effects: {sorted(_REGISTRY)}"
        ) from None


def registered_effects() -> list[type[Effect]]:
    """Every registered effect, by category then name."""
    _load_entry_points()
    return sorted(_REGISTRY.values(), key=lambda e: (CATEGORIES.index(e.category), e.name))


_ENTRY_POINTS_LOADED = False


def _load_entry_points() -> None:
    """Import the effects of the ``ballast.effects`` entry-point group, once."""
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group="ballast.effects"):
        obj = ep.load()
        if isinstance(obj, type) and issubclass(obj, Effect) and obj.name not in _REGISTRY:
            register(obj)
