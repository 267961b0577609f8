"""The model: a base case plus an ordered set of effects, simulated exactly.

Like pvlib's ModelChain, a model is assembled from swappable parts named by string (or given as
effect classes), and every requirement of every part is checked before the first run.
Parameters are addressed as ``"effect.param"`` and, for the base, ``"base.NAME"``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.blas import one_blas_thread
from pipeline.physics.assembly import Beam, StructureSpec, System, assemble
from pipeline.physics.effects import (
    Effect,
    EffectError,
    LoadCase,
    Param,
    ParamSetting,
    get_effect,
)
from pipeline.physics.fd import Grid
from pipeline.physics.lti import ExactSolver
from pipeline.physics.moving_mass import TimeVaryingError, simulate_time_varying
from pipeline.physics.trains import APPROACH_M, Train, load_kinks, nodal_loads

#: Spacing (m) of the default grid; see :func:`default_dx` and docs/physics.md for the
#: measured discretization error.
DEFAULT_DX_M = 0.25


#: Truncation for searches: modes to 200 Hz and with a static gain above 1e-4 of the largest are
#: integrated, the rest respond statically (about 0.02 um at the laser under the paper's train,
#: a hundredth of the laser noise, for a twentieth of the run time).
FAST = (200.0, 1e-4)

#: Samples :meth:`Model.simulate` runs before a record that starts after the train's entry.
MAX_LEAD_SAMPLES = 2_000_000


def default_dx(span_m: float) -> float:
    """Default grid spacing for a span (m): the nearest even number of intervals to
    ``span_m / 0.25``, so that midspan is a node.

    At 0.25 m the discretization error of the midspan deflection under the paper's train is
    below a third of the 2 micrometre laser noise (measured in tests/physics/test_dx.py).
    """
    n = max(4, 2 * round(span_m / (2 * DEFAULT_DX_M)))
    return span_m / n


@dataclass(frozen=True)
class BridgeCase:
    """What a passage's model starts from: campaign, beam updating and manifest values.

    Parameters
    ----------
    span_m, mass_kg_m, EI_Nm2 : float
        Span (m), bridge mass per length (kg/m), bending stiffness (N m^2).
    train : Train
        The passage's train.
    speed_m_s : float
        The manifest's speed (m/s).
    x_out_m : tuple of float
        Positions along the span where the deflection is wanted (the lasers) (m).
    track : Beam or None
        Rail properties, when known.
    """

    span_m: float
    mass_kg_m: float
    EI_Nm2: float
    train: Train
    speed_m_s: float
    x_out_m: tuple[float, ...] = ()
    track: Beam | None = None

    @classmethod
    def for_passage(
        cls, manifest, passage_id: str, EI_Nm2: float, x_out_m: tuple[float, ...]
    ) -> BridgeCase:
        """A passage's case from a campaign manifest (:class:`schemas.campaign.Manifest`): its
        bridge, track, train and speed, with ``EI_Nm2`` from beam updating."""
        passage = next((p for p in manifest.passages if p.id == passage_id), None)
        if passage is None:
            raise ValueError(
                f"no passage {passage_id!r}; the manifest has {[p.id for p in manifest.passages]}"
            )
        b = manifest.bridge
        track = Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None
        train = Train.from_manifest(passage.train, manifest.trains[passage.train].model_dump())
        return cls(
            b.span_m, b.mass_per_length_kg_m, EI_Nm2, train, passage.speed_kmh / 3.6, x_out_m, track
        )

    def __post_init__(self) -> None:
        for key in ("span_m", "mass_kg_m", "EI_Nm2", "speed_m_s"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a finite number > 0, got {value!r}")
        for x in self.x_out_m:
            if not 0.0 <= x <= self.span_m:
                raise ValueError(f"output position {x!r} m outside the span [0, {self.span_m}] m")


@dataclass(frozen=True)
class FitParameter:
    """One entry of the model's parameter vector (``key`` is ``"effect.param"``)."""

    key: str
    value: float
    bounds: tuple[float, float]
    fit: bool
    unit: str


#: Largest baseline error (m) the base model's ``offset_m`` may take: a laser's slow wander is
#: of micrometres; a larger shift is a sensor effect (``sensor_drift``) or a bad record.
OFFSET_BOUND_M = 1e-4


def base_params(case: BridgeCase) -> tuple[Param, ...]:
    """The base model's own parameters: EI (from beam updating), the entry time and the
    record's baseline error.

    The record's zero is the median of its first quiet second (pipeline/signal/passage.py); a
    laser whose reading wanders slowly (a micrometre over a second) leaves that zero off by
    about the wander, which a fit without ``offset_m`` absorbs into EI (0.2 % per micrometre
    under the paper's train) and the diagnosis then explains by a stand-in.
    """
    return (
        Param(
            "EI_Nm2",
            "N m^2",
            case.EI_Nm2,
            (0.5 * case.EI_Nm2, 1.5 * case.EI_Nm2),
            case.EI_Nm2,
            "bending stiffness of the bridge",
        ),
        Param(
            "t_entry_s",
            "s",
            0.0,
            (-1e9, 1e9),
            0.0,
            "time of the train front at x = 0, on the record's time axis",
        ),
        Param(
            "offset_m",
            "m",
            0.0,
            (-OFFSET_BOUND_M, OFFSET_BOUND_M),
            0.0,
            "the record's zero minus the bridge at rest (the baseline, a median of the quiet "
            "record, is off by a laser's slow wander)",
        ),
    )


BASE_FIT_DEFAULTS = {"EI_Nm2": False, "t_entry_s": True, "offset_m": True}
#: The record's own parameters (where its time and its zero are): fitted, but a sensitivity
#: study of the model holds them at their calibrated values.
RECORD_KEYS = ("base.t_entry_s", "base.offset_m")


def resolve_effect(effect: str | type[Effect] | Effect) -> type[Effect]:
    """An effect class from a registered name, a class or an instance."""
    if isinstance(effect, str):
        return get_effect(effect)
    if isinstance(effect, type) and issubclass(effect, Effect):
        return effect
    if isinstance(effect, Effect):
        return type(effect)
    raise EffectError(f"an effect must be a name, an Effect class or instance, got {effect!r}")


class Model:
    """Base case plus effects, with exact simulation of the bridge deflection.

    Parameters
    ----------
    case : BridgeCase
        The base case.
    effects : sequence
        Effects in order of application: names, classes, or ``(effect, settings)`` pairs whose
        settings map parameter names to :class:`ParamSetting` or plain values.
    base : mapping, optional
        Overrides of base parameters (``{"EI_Nm2": ParamSetting(...)}``).
    dx_m : float, optional
        Grid spacing (m); :func:`default_dx` otherwise.
    truncation : tuple of (float, float), optional
        ``(f_max_Hz, gain_rtol)`` of a truncated solver (:class:`ExactSolver`): modes above
        ``f_max_Hz`` or with a static gain below ``gain_rtol`` of the largest respond statically.
        :data:`FAST` is the setting for searches and sensitivity studies (its error is measured
        in tests/physics/test_sine_basis.py); every mode is integrated by default.

    Notes
    -----
    The train's implied effects (:meth:`pipeline.physics.trains.Train.implied_effects`, e.g.
    ``load_scale`` for nominal loads) are added first when the model lacks them.

    Raises
    ------
    EffectError
        For an unknown effect or parameter, a value out of bounds, a duplicate effect, or an
        effect whose requirements the case does not meet (e.g. ``ballast_coupling`` without
        track properties).
    """

    def __init__(
        self,
        case: BridgeCase,
        effects: Sequence[object] = (),
        *,
        base: Mapping[str, ParamSetting | float] | None = None,
        dx_m: float | None = None,
        truncation: tuple[float, float] | None = None,
    ) -> None:
        self.case = case
        self.truncation = truncation
        self.dx_m = default_dx(case.span_m) if dx_m is None else float(dx_m)
        self.grid = Grid.from_dx(case.span_m, self.dx_m)
        self.effects: list[type[Effect]] = []
        self._settings: dict[str, ParamSetting] = {}
        self._units: dict[str, str] = {}
        self._declare("base", base_params(case), base or {}, BASE_FIT_DEFAULTS)
        #: What the model did on its own that a user should be told.
        self.notes: list[str] = []
        effects = list(effects)
        named = {resolve_effect(e[0] if isinstance(e, tuple) else e).name for e in effects}
        for name, reason in reversed(case.train.implied_effects().items()):
            if name not in named:
                effects.insert(0, name)
                self.notes.append(reason)
        for item in effects:
            eff, settings = item if isinstance(item, tuple) else (item, {})
            cls = resolve_effect(eff)
            if cls in self.effects:
                raise EffectError(f"effect {cls.name!r} appears twice in the model")
            self._check_requirements(cls)
            self.effects.append(cls)
            self._declare(cls.name, cls.params, settings, {})
        self._solvers: OrderedDict[StructureSpec, ExactSolver] = OrderedDict()

    def _check_requirements(self, cls: type[Effect]) -> None:
        for other in self.effects:
            if other.name in cls.conflicts or cls.name in other.conflicts:
                raise EffectError(
                    f"effect {cls.name!r} cannot be combined with {other.name!r} (declared in "
                    f"{(cls if other.name in cls.conflicts else other).name!r}'s conflicts)"
                )
        for need in cls.requires:
            if need == "track" and self.case.track is None:
                raise EffectError(
                    f"effect {cls.name!r} needs the track's properties: set "
                    "[bridge.track] mass_per_length_kg_m and EI_Nm2 in campaign.toml"
                )

    def _declare(
        self,
        owner: str,
        params: Iterable[Param],
        settings: Mapping[str, ParamSetting | float],
        fit_defaults: Mapping[str, bool],
    ) -> None:
        declared = {p.name: p for p in params}
        unknown = sorted(set(settings) - set(declared))
        if unknown:
            raise EffectError(
                f"{owner}: unknown parameter(s) {unknown}; allowed: {sorted(declared) or 'none'}"
            )
        for name, p in declared.items():
            key = f"{owner}.{name}"
            s = settings.get(name)
            fit_default = fit_defaults.get(name, True)
            if isinstance(s, ParamSetting):
                s = p.setting(key, s.value, s.fit, s.bounds, fit_default)
            else:
                s = p.setting(key, s, None, None, fit_default)
            self._settings[key] = s
            self._units[key] = p.unit

    def settings(self, owner: str) -> dict[str, ParamSetting]:
        """The settings of ``owner``'s parameters (an effect name, or ``"base"``)."""
        prefix = f"{owner}."
        return {k[len(prefix) :]: s for k, s in self._settings.items() if k.startswith(prefix)}

    def with_effect(self, effect: str | type[Effect]) -> Model:
        """A new model with the same settings and ``effect`` appended (at its defaults)."""
        effects = [(cls, self.settings(cls.name)) for cls in self.effects]
        return Model(
            self.case,
            [*effects, effect],
            base=self.settings("base"),
            dx_m=self.dx_m,
            truncation=self.truncation,
        )

    def with_dx(self, dx_m: float) -> Model:
        """The same model on another grid spacing (m)."""
        effects = [(cls, self.settings(cls.name)) for cls in self.effects]
        return Model(
            self.case, effects, base=self.settings("base"), dx_m=dx_m, truncation=self.truncation
        )

    def with_truncation(self, truncation: tuple[float, float] | None) -> Model:
        """The same model with another solver truncation (``None``: every mode)."""
        clone = object.__new__(Model)
        clone.__dict__.update(self.__dict__)
        clone.truncation = truncation
        clone._solvers = OrderedDict()
        return clone

    def shared_keys(self) -> list[str]:
        """Parameters of the structure (the base EI and structural effects), which passages
        over the same bridge share in a joint calibration; the rest belong to one passage."""
        structural = {cls.name for cls in self.effects if cls.category == "structure"}
        return [k for k in self._settings if k == "base.EI_Nm2" or k.split(".", 1)[0] in structural]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_solvers"] = OrderedDict()  # rebuilt on demand in the receiving process
        return state

    @property
    def parameters(self) -> list[FitParameter]:
        """The parameter vector: every base and effect parameter with its setting."""
        return [
            FitParameter(k, s.value, s.bounds, s.fit, self._units[k])
            for k, s in self._settings.items()
        ]

    def values(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """Parameter values with ``overrides`` applied (unknown keys are an error)."""
        v = {k: s.value for k, s in self._settings.items()}
        for k, x in (overrides or {}).items():
            if k not in v:
                raise EffectError(f"unknown parameter {k!r}; the model has {sorted(v)}")
            v[k] = float(x)
        return v

    def _effect_values(self, cls: type[Effect], v: Mapping[str, float]) -> dict[str, float]:
        return {p.name: v[f"{cls.name}.{p.name}"] for p in cls.params}

    def structure(self, values: Mapping[str, float] | None = None) -> StructureSpec:
        """The structure spec at the given parameter values."""
        v = self.values(values)
        c = self.case
        spec = StructureSpec(self.grid, Beam(c.mass_kg_m, v["base.EI_Nm2"]), c.track)
        for cls in self.effects:
            spec = cls().structure(spec, self._effect_values(cls, v))
        return spec

    def system(self, values: Mapping[str, float] | None = None) -> System:
        """The assembled system at the given parameter values."""
        v = self.values(values)
        system = assemble(self.structure(v))
        for cls in self.effects:
            system = cls().system(system, self._effect_values(cls, v))
        return system

    def load_case(self, values: Mapping[str, float] | None = None) -> LoadCase:
        """The load case at the given parameter values."""
        v = self.values(values)
        case = LoadCase.of(self.case.train, self.case.speed_m_s)
        for cls in self.effects:
            case = cls().loads(case, self._effect_values(cls, v))
        return case

    def solver(self, values: Mapping[str, float] | None = None) -> ExactSolver:
        """The exact solver for the structure at these values (cached for a few specs)."""
        v = self.values(values)
        spec = self.structure(v)
        has_system_hook = any(cls.system is not Effect.system for cls in self.effects)
        if not has_system_hook and spec in self._solvers:
            self._solvers.move_to_end(spec)
            return self._solvers[spec]
        f_max, rtol = self.truncation or (None, 0.0)
        solver = ExactSolver(self.system(v), f_max_Hz=f_max, gain_rtol=rtol)
        if not has_system_hook:
            self._solvers[spec] = solver
            while len(self._solvers) > 8:
                self._solvers.popitem(last=False)
        return solver

    def _outputs(self, x_out_m: Sequence[float] | None) -> np.ndarray:
        x_out = self.case.x_out_m if x_out_m is None else tuple(x_out_m)
        if not x_out:
            raise ValueError("no output positions: give x_out_m or set them in the case")
        return np.asarray(x_out, dtype=float)

    def _measure(self, t_rel: np.ndarray, w: np.ndarray, v: Mapping[str, float]) -> np.ndarray:
        w = w + v["base.offset_m"]
        for cls in self.effects:
            w = cls().output(t_rel, w, self._effect_values(cls, v))
        return w

    @one_blas_thread
    def simulate_static(
        self,
        t_s: np.ndarray,
        values: Mapping[str, float] | None = None,
        x_out_m: Sequence[float] | None = None,
    ) -> np.ndarray:
        """Deflection (m) with the loads applied statically (``K w = f`` at every time)."""
        v = self.values(values)
        system = self.system(v)
        lc = self.load_case(v)
        t_rel = np.atleast_1d(np.asarray(t_s, float)) - v["base.t_entry_s"]
        x_load = self.structure(v).load_x_m()
        u = nodal_loads(lc.forces, lc.speed_m_s, t_rel, x_load, spread_m=lc.spread_m)
        c = system.output_matrix(self._outputs(x_out_m))
        w = c @ np.linalg.solve(system.K, system.load_matrix() @ u)
        return self._measure(t_rel, w, v)

    @one_blas_thread
    def simulate(
        self,
        t_s: np.ndarray,
        values: Mapping[str, float] | None = None,
        x_out_m: Sequence[float] | None = None,
    ) -> np.ndarray:
        """Bridge deflection (m, positive up) at the output positions.

        Parameters
        ----------
        t_s : numpy.ndarray
            Uniformly spaced, ascending times (s) on the record's axis; the train front is at
            x = 0 at ``base.t_entry_s``.  The bridge is at rest before the train.
        values : mapping, optional
            Parameter overrides (``"effect.param"`` -> value).
        x_out_m : sequence of float, optional
            Output positions (m); the case's ``x_out_m`` otherwise.

        Returns
        -------
        numpy.ndarray
            ``(n_out, len(t_s))`` deflections (m).
        """
        t = np.asarray(t_s, dtype=float)
        if t.ndim != 1 or len(t) < 2:
            raise ValueError("t_s must be a 1-D array of at least two times")
        dt = (t[-1] - t[0]) / (len(t) - 1)
        if not dt > 0 or np.abs(np.diff(t) - dt).max() > 1e-6 * dt:
            raise ValueError("t_s must be uniformly spaced and ascending")
        v = self.values(values)
        x_out = self._outputs(x_out_m)
        t_rel = t - v["base.t_entry_s"]
        forces = self.load_case(v)
        # at rest before the front reaches the first node's hat, one cell before the support
        # (with the held track, one cell before its approach rail)
        x_load = self.structure(v).load_x_m()
        t_rest = (x_load[0] - APPROACH_M - forces.spread_m) / forces.speed_m_s
        lead = max(0, math.ceil((t_rel[0] - t_rest) / dt - 1e-9))
        if lead > MAX_LEAD_SAMPLES:
            raise ValueError(
                f"the record starts {t_rel[0]:.1f} s after the train's entry (base.t_entry_s = "
                f"{v['base.t_entry_s']}): more than {MAX_LEAD_SAMPLES} samples to simulate "
                "before it"
            )
        t_run = np.concatenate([t_rel[0] - dt * np.arange(lead, 0, -1), t_rel])
        riders = forces.riders
        if riders.active:
            if forces.spread_m > 0:
                raise EffectError(
                    "a load spread cannot be combined with masses or bodies moving with the "
                    "loads (the time-varying path loads points)"
                )
            try:
                w = simulate_time_varying(
                    self.system(v), forces.forces, forces.speed_m_s, t_run, riders, x_out
                )[:, lead:]
            except TimeVaryingError as exc:
                raise EffectError(str(exc)) from None
            return self._measure(t_rel, w, v)
        solver = self.solver(v)
        args = (forces.forces, forces.speed_m_s, t_run, x_load)
        u = nodal_loads(*args, spread_m=forces.spread_m, sparse=True)
        kinks = load_kinks(*args, spread_m=forces.spread_m)
        w = solver.run(u, dt, solver.output_matrix(x_out), kinks)[:, lead:]
        return self._measure(t_rel, w, v)
