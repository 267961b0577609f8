"""Velocity study: dynamic amplification of the midspan deflection against train speed.

``A = max_t |w(L/2, t)| / max_t |w_static(L/2, t)|`` (the paper's Eq. 28) with the static
response computed exactly (``K w = f`` for every train position) rather than at 30 km/h,
plotted against the paper's ``alpha = (v / L_v) / f1`` (Eqs. 27, 29).  Note that the paper's
first cancellation at alpha = 0.33 is in Fryba's ``alpha_F = v / (2 f1 L)``, not in this alpha.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.model import Model
from pipeline.physics.trains import APPROACH_M, Forces, clearing_time_s, load_kinks, nodal_loads

#: Speeds (km/h) of the paper's Fig. 13 study.
PAPER_SPEEDS_KMH = np.arange(5.0, 1500.0 + 1e-9, 5.0)
#: Damping ratios (bridge_damping zeta) of the default study.
DEFAULT_ZETAS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5)


@dataclass
class Curve:
    """One damping value's curve: speeds, alpha, DAF and the free vibration after the train."""

    zeta: float
    speed_kmh: np.ndarray
    alpha: np.ndarray
    daf: np.ndarray
    free_after_m: np.ndarray = field(repr=False)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (docs/tutorial.md)."""
        return {
            "zeta": self.zeta,
            "speed_kmh": self.speed_kmh.tolist(),
            "alpha": self.alpha.tolist(),
            "daf": self.daf.tolist(),
            "free_after_m": self.free_after_m.tolist(),
        }


@dataclass
class VelocityStudy:
    """Result of :func:`velocity_study`."""

    f1_Hz: float
    L_v_m: float
    x_m: float
    static_max_m: float
    curves: list[Curve]

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form with the keys of docs/tutorial.md."""
        return {
            "f1_Hz": self.f1_Hz,
            "L_v_m": self.L_v_m,
            "x_m": self.x_m,
            "static_max_m": self.static_max_m,
            "curves": [c.as_dict() for c in self.curves],
        }


def static_peak(
    model: Model, forces: Forces, x_m: float, values: dict[str, float], spread_m: float = 0.0
) -> float:
    """Largest static deflection magnitude (m) at ``x_m`` as the forces cross (exact solve)."""
    system = model.system(values)
    h = model.grid.h
    x_load = model.structure(values).load_x_m()
    fronts = np.arange(x_load[0], model.case.span_m + forces.offsets_m.max() + h, h / 16)
    u = nodal_loads(forces, 1.0, fronts, x_load, spread_m=spread_m)
    w = system.output_matrix(np.array([x_m])) @ np.linalg.solve(system.K, system.load_matrix() @ u)
    return float(np.abs(w).max())


def velocity_study(
    model: Model,
    *,
    zetas: Sequence[float] = DEFAULT_ZETAS,
    speeds_kmh: Sequence[float] | np.ndarray = PAPER_SPEEDS_KMH,
    forces: Forces | None = None,
    L_v_m: float | None = None,
    x_m: float | None = None,
    free_periods: float = 3.0,
    progress: Callable[[int, int], None] | None = None,
) -> VelocityStudy:
    """Dynamic amplification against speed for several bridge damping ratios.

    Parameters
    ----------
    model : Model
        The model; ``bridge_damping.zeta`` is set to each of ``zetas`` (the effect is added if
        the model lacks it).  Other parameters stay at their values.
    zetas : sequence of float
        Damping ratios at bending modes 1 and 3.
    speeds_kmh : sequence of float
        Train speeds (km/h).
    forces : Forces, optional
        Moving forces; the model's load case otherwise.
    L_v_m : float, optional
        Vehicle length of the paper's alpha; the train's most frequent vehicle length otherwise.
    x_m : float, optional
        Where the deflection is taken (m); midspan by default.
    free_periods : float
        Length of the record after the last force leaves, in first-mode periods.
    progress : callable, optional
        ``progress(done, total)`` after each simulation.
    """
    if "bridge_damping" not in [e.name for e in model.effects]:
        model = model.with_effect("bridge_damping")
    base_values = model.values()
    lc = model.load_case(base_values)
    forces = lc.forces if forces is None else forces
    x = model.case.span_m / 2 if x_m is None else float(x_m)
    L_v = model.case.train.dominant_length_m() if L_v_m is None else float(L_v_m)
    f1 = float(natural_frequencies(model.system({**base_values, "bridge_damping.zeta": 0.0}), 1)[0])
    spread = lc.spread_m
    w_static = static_peak(model, forces, x, base_values, spread)
    speeds = np.asarray(speeds_kmh, dtype=float)
    total, done = len(zetas) * len(speeds), 0
    curves = []
    for zeta in zetas:
        values = {**base_values, "bridge_damping.zeta": float(zeta)}
        solver = model.solver(values)
        c_out = solver.output_matrix(np.array([x]))
        daf = np.empty(len(speeds))
        free = np.empty(len(speeds))
        for j, v_kmh in enumerate(speeds):
            v = v_kmh / 3.6
            dt = min(1e-3, 1 / (40 * f1))
            t_clear = clearing_time_s(forces, v, model.case.span_m)
            x_load = model.structure(values).load_x_m()
            t_start = (x_load[0] - APPROACH_M - spread) / v
            t = np.arange(t_start, t_clear + free_periods / f1 + dt, dt)
            args = (forces, v, t, x_load)
            u = nodal_loads(*args, spread_m=spread, sparse=True)
            w = solver.run(u, dt, c_out, load_kinks(*args, spread_m=spread))[0]
            daf[j] = np.abs(w).max() / w_static
            free[j] = np.abs(w[t > t_clear]).max()
            done += 1
            if progress is not None:
                progress(done, total)
        curves.append(Curve(float(zeta), speeds, speeds / 3.6 / (L_v * f1), daf, free))
    return VelocityStudy(f1, L_v, x, w_static, curves)
