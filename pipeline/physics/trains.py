"""Trains as vehicles with axles, and the moving forces they put on the deck.

A train is read from the manifest's ``[trains.NAME]`` table (docs/formats.md section 2): vehicles in
running order, each with its length, axle offsets from its front and axle loads, optionally
repeated.  Positions are measured behind the train's front, loads are forces in newtons.

The base model lumps the train by the paper's junction rule (Aloisio et al., Eqs. 3-5): one
force at each vehicle junction and at the two ends of the train, carrying half the weight of
each vehicle it touches, so N vehicles give N + 1 forces.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse

APPROACH_M = 0.6
"""Length (m) over which a force arrives on a support node from the approach (and leaves it
beyond the far support): one sleeper spacing, over which the rail spreads a point force onto
its supports (EN 1991-2:2003, 6.3.6.2).  A physical length, not the grid's, so that with
elastic bearings the support's load history, and the model, converge as the grid is refined."""


class TrainError(ValueError):
    """A train description that cannot be used; the message names the key."""


@dataclass(frozen=True)
class Vehicle:
    """One vehicle: length (m), axle offsets from its front (m) and axle loads (N)."""

    name: str
    length_m: float
    axle_offsets_m: tuple[float, ...]
    axle_loads_N: tuple[float, ...]

    def __post_init__(self) -> None:
        where = f"vehicle {self.name!r}"
        if not self.length_m > 0:
            raise TrainError(f"{where}: length_m must be > 0, got {self.length_m!r}")
        if len(self.axle_offsets_m) != len(self.axle_loads_N):
            raise TrainError(
                f"{where}: axle_offsets_m has {len(self.axle_offsets_m)} entries but "
                f"axle_loads_kN has {len(self.axle_loads_N)}"
            )
        if not self.axle_offsets_m:
            raise TrainError(f"{where}: axle_offsets_m is empty; a vehicle needs an axle")
        for x in self.axle_offsets_m:
            if not 0.0 <= x <= self.length_m:
                raise TrainError(
                    f"{where}: axle offset {x!r} m lies outside [0, {self.length_m}] m"
                )
        for p in self.axle_loads_N:
            if not (np.isfinite(p) and p >= 0):
                raise TrainError(f"{where}: axle load must be finite and >= 0, got {p!r} N")

    @property
    def weight_N(self) -> float:
        """Sum of the axle loads (N)."""
        return float(sum(self.axle_loads_N))


@dataclass(frozen=True)
class Forces:
    """Moving point forces: positions behind the train's front (m) and magnitudes (N)."""

    offsets_m: np.ndarray
    loads_N: np.ndarray

    @property
    def length_m(self) -> float:
        """Distance from the first to the last force (m)."""
        return float(self.offsets_m.max() - self.offsets_m.min())

    @property
    def total_N(self) -> float:
        """The sum of the forces (N)."""
        return float(self.loads_N.sum())

    def scaled(self, factor: float) -> Forces:
        """The same forces times ``factor``."""
        return Forces(self.offsets_m, self.loads_N * factor)


@dataclass(frozen=True)
class Train:
    """A train: vehicles in running order.

    Parameters
    ----------
    vehicles : tuple of Vehicle
        In running order, repeats expanded.
    weights_known : bool
        False when the axle loads are nominal (a load scale is then fitted).
    name : str
        The manifest key.
    """

    vehicles: tuple[Vehicle, ...]
    weights_known: bool = True
    name: str = "train"

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise TrainError(f"train {self.name!r}: no vehicles")

    @classmethod
    def from_manifest(cls, name: str, table: Mapping[str, Any]) -> Train:
        """Build a train from a manifest ``[trains.NAME]`` table (loads in kN there).

        Raises
        ------
        TrainError
            For a missing or malformed key, naming ``trains.NAME.vehicles[i].KEY``.
        """
        where = f"trains.{name}"
        allowed = {"vehicles", "weights_known"}
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise TrainError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        if "vehicles" not in table:
            raise TrainError(f"{where}: missing key 'vehicles'")
        vehicles: list[Vehicle] = []
        v_allowed = {"name", "length_m", "axle_offsets_m", "axle_loads_kN", "repeat"}
        for i, v in enumerate(table["vehicles"]):
            vwhere = f"{where}.vehicles[{i}]"
            if not isinstance(v, Mapping):
                raise TrainError(f"{vwhere}: expected a table, got {type(v).__name__}")
            unknown = sorted(set(v) - v_allowed)
            if unknown:
                raise TrainError(
                    f"{vwhere}: unknown key(s) {unknown}; allowed: {sorted(v_allowed)}"
                )
            for key in ("length_m", "axle_offsets_m", "axle_loads_kN"):
                if key not in v:
                    raise TrainError(f"{vwhere}: missing key {key!r}")
            repeat = v.get("repeat", 1)
            if not isinstance(repeat, int) or repeat < 1:
                raise TrainError(f"{vwhere}.repeat: expected an integer >= 1, got {repeat!r}")
            try:
                vehicle = Vehicle(
                    name=str(v.get("name", f"vehicle{i}")),
                    length_m=float(v["length_m"]),
                    axle_offsets_m=tuple(float(x) for x in v["axle_offsets_m"]),
                    axle_loads_N=tuple(1e3 * float(p) for p in v["axle_loads_kN"]),
                )
            except TrainError as exc:
                raise TrainError(f"{vwhere}: {exc}") from None
            except (TypeError, ValueError) as exc:
                raise TrainError(f"{vwhere}: {exc}") from None
            vehicles.extend([vehicle] * repeat)
        weights_known = table.get("weights_known", True)
        if not isinstance(weights_known, bool):
            raise TrainError(
                f"{where}.weights_known: expected true or false, got {weights_known!r}"
            )
        return cls(tuple(vehicles), weights_known, name)

    @property
    def length_m(self) -> float:
        """Total length of the train (m)."""
        return float(sum(v.length_m for v in self.vehicles))

    def axles(self) -> Forces:
        """The real axles: offsets behind the front (m) and loads (N)."""
        offsets, loads, front = [], [], 0.0
        for v in self.vehicles:
            offsets.extend(front + np.asarray(v.axle_offsets_m))
            loads.extend(v.axle_loads_N)
            front += v.length_m
        return Forces(np.asarray(offsets, float), np.asarray(loads, float))

    def lumped(self) -> Forces:
        """The paper's junction rule: N vehicles give N + 1 forces (Eq. 5)."""
        ends = np.concatenate([[0.0], np.cumsum([v.length_m for v in self.vehicles])])
        half = np.array([0.5 * v.weight_N for v in self.vehicles])
        loads = np.zeros(len(ends))
        loads[:-1] += half
        loads[1:] += half
        return Forces(ends, loads)

    def implied_effects(self) -> dict[str, str]:
        """Effects every model of this train carries, each with the reason a user is told:
        ``load_scale`` when the axle loads are nominal (``weights_known = false``)."""
        if self.weights_known:
            return {}
        return {
            "load_scale": f"train {self.name!r} has weights_known = false: its loads are "
            "nominal and load_scale.scale is fitted"
        }

    def dominant_length_m(self) -> float:
        """The vehicle length that recurs most (ties: the longest): L_v of the paper's Eq. 27."""
        lengths = [round(v.length_m, 6) for v in self.vehicles]
        return float(max(set(lengths), key=lambda x: (lengths.count(x), x)))


def equal_forces(n: int, spacing_m: float, load_N: float) -> Forces:
    """``n`` equal forces at a constant spacing, the first at the front."""
    return Forces(spacing_m * np.arange(n, dtype=float), np.full(n, float(load_N)))


def paper_train() -> Train:
    """The train of the paper's Table 3: two 5 m locomotives of 300 kN, seven 22 m cars of 600 kN.

    Axles as in docs/formats.md's manifest (loco axles at 1 and 4 m, car bogies at
    2.5, 5, 17 and 19.5 m), 150 kN each.
    """
    loco = Vehicle("loco", 5.0, (1.0, 4.0), (150e3, 150e3))
    car = Vehicle("car", 22.0, (2.5, 5.0, 17.0, 19.5), (150e3,) * 4)
    return Train((loco, loco) + (car,) * 7, True, "paper-2L7C")


def _as_times(t: Sequence[float] | np.ndarray) -> np.ndarray:
    return np.atleast_1d(np.asarray(t, dtype=float))


def nodal_loads(
    forces: Forces,
    speed_m_s: float,
    t_s: Sequence[float] | np.ndarray,
    node_x_m: np.ndarray,
    *,
    spread_m: float = 0.0,
    sparse: bool = False,
) -> np.ndarray | scipy.sparse.csc_array:
    """Nodal force history of moving forces (N, positive up; the train pushes down).

    Each force at ``x = v t - offset`` is shared between the two nodes around it by linear
    shape functions (the consistent load of a point force on hat functions), so the nodal
    history is continuous and piecewise linear in time.  The supports' hat functions reach
    :data:`APPROACH_M` beyond the span, so a force arrives on a bearing node gradually; on
    fixed supports that share is carried by the support and never enters the model.

    Parameters
    ----------
    forces : Forces
        Offsets behind the front (m) and magnitudes (N, downward).
    speed_m_s : float
        Train speed (m/s); the front is at x = 0 at t = 0.
    t_s : array_like
        Times (s) from the front's entry, ascending.
    node_x_m : numpy.ndarray
        Uniformly spaced node positions from 0 to L, supports included (or beyond the span, the
        held track's approach rails: the ramps then lead onto its first and last nodes).
    spread_m : float
        Width of a uniform patch over which each force is spread (m); 0 for point forces.
        The patch is integrated with 8-point Gauss-Legendre quadrature.
    sparse : bool
        Return a sparse matrix (each force touches two nodes at a time).

    Returns
    -------
    numpy.ndarray or scipy.sparse.csc_array
        ``(len(node_x_m), len(t_s))`` nodal forces (N).
    """
    t = _as_times(t_s)
    n_nodes = len(node_x_m)
    h = (node_x_m[-1] - node_x_m[0]) / (n_nodes - 1)
    offsets, loads = _spread(forces, spread_m)
    offsets = offsets + node_x_m[0]  # positions from the first node
    span = h * (n_nodes - 1)
    a = APPROACH_M
    bounds = np.searchsorted(t, np.stack([offsets - a, offsets + span + a]) / speed_m_s)
    rows, cols, vals = [], [], []
    for k in range(len(loads)):
        lo, hi = bounds[0, k], bounds[1, k]
        x = speed_m_s * t[lo:hi] - offsets[k]
        s = x / h
        i = np.floor(s).astype(np.intp)
        frac = s - i
        col = np.arange(lo, hi)
        before, beyond = x < 0, x >= span
        # the approach ramps: the share of the support node rises over APPROACH_M
        i[before], frac[before] = -1, 1.0 + x[before] / a
        i[beyond], frac[beyond] = n_nodes - 1, (x[beyond] - span) / a
        for node, share in ((i, 1.0 - frac), (i + 1, frac)):
            on = (node >= 0) & (node <= n_nodes - 1)
            rows.append(node[on])
            cols.append(col[on])
            vals.append(-loads[k] * share[on])
    shape = (n_nodes, len(t))
    if not rows:
        return scipy.sparse.csc_array(shape) if sparse else np.zeros(shape)
    coo = scipy.sparse.coo_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=shape
    )
    return coo.tocsc() if sparse else coo.toarray()


@dataclass(frozen=True)
class Kinks:
    """Where the nodal load histories of moving forces bend between samples.

    A force crossing node ``j`` changes the slope of the nodal histories of nodes
    ``j - 1, j, j + 1`` by ``slope * weights`` with ``slope = -P v / h`` (N/s): ``[+1, -2, +1]``
    inside the span (hat functions), and at the supports and the ends of their approach ramps
    (``j = -1, 0, N, N + 1``, the ramps :data:`APPROACH_M` long) the weights of those ramps.
    Linear interpolation between samples misses these bends; the
    exact solver adds them back (:meth:`pipeline.physics.lti.ExactSolver.run`).

    Attributes
    ----------
    step : numpy.ndarray
        Index k of the sample interval ``(t_k, t_k+1)`` holding the bend.
    offset_s : numpy.ndarray
        Time of the bend after ``t_k`` (s).
    node : numpy.ndarray
        Node index j the force sits on (from -1 to N + 1: the supports' approach cells).
    slope_N_s : numpy.ndarray
        ``-P v / h`` (N/s).
    weights : numpy.ndarray
        ``(n_kinks, 3)`` multipliers of the slope on nodes ``j - 1, j, j + 1``.
    """

    step: np.ndarray
    offset_s: np.ndarray
    node: np.ndarray
    slope_N_s: np.ndarray
    weights: np.ndarray


def load_kinks(
    forces: Forces,
    speed_m_s: float,
    t_s: np.ndarray,
    node_x_m: np.ndarray,
    *,
    spread_m: float = 0.0,
) -> Kinks:
    """The bends of :func:`nodal_loads` strictly inside the sample intervals of ``t_s``.

    ``t_s`` must be uniformly spaced and ascending.
    """
    t = _as_times(t_s)
    n_nodes = len(node_x_m)
    h = (node_x_m[-1] - node_x_m[0]) / (n_nodes - 1)
    offsets, loads = _spread(forces, spread_m)
    offsets = offsets + node_x_m[0]  # positions from the first node
    dt = (t[-1] - t[0]) / (len(t) - 1)
    nodes = np.arange(-1, n_nodes + 1)
    x_kink = nodes * h
    x_kink[0], x_kink[-1] = -APPROACH_M, (n_nodes - 1) * h + APPROACH_M
    t_kink = (x_kink[None, :] + offsets[:, None]) / speed_m_s
    pos = (t_kink - t[0]) / dt
    step = np.floor(pos).astype(np.intp)
    offset = (pos - step) * dt
    inside = (step >= 0) & (step < len(t) - 1) & (offset > 1e-12 * dt) & (offset < dt * (1 - 1e-12))
    slope = np.broadcast_to((-loads * speed_m_s / h)[:, None], t_kink.shape)
    node = np.broadcast_to(nodes[None, :], t_kink.shape)
    r = h / APPROACH_M
    per_node = np.tile([1.0, -2.0, 1.0], (len(nodes), 1))
    per_node[0] = [0.0, 0.0, r]
    per_node[1] = [0.0, -1.0 - r, 1.0]
    per_node[-2] = [1.0, -1.0 - r, 0.0]
    per_node[-1] = [r, 0.0, 0.0]
    weights = np.broadcast_to(per_node[None], (*t_kink.shape, 3))
    return Kinks(step[inside], offset[inside], node[inside], slope[inside], weights[inside])


def _spread(forces: Forces, spread_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and loads, each force split into 8 Gauss-Legendre points over ``spread_m``."""
    if spread_m <= 0:
        return forces.offsets_m, forces.loads_N
    xi, wi = np.polynomial.legendre.leggauss(8)
    offsets = (forces.offsets_m[:, None] + 0.5 * spread_m * xi[None, :]).ravel()
    loads = (forces.loads_N[:, None] * 0.5 * wi[None, :]).ravel()
    return offsets, loads


def clearing_time_s(forces: Forces, speed_m_s: float, span_m: float) -> float:
    """Time (s) from the front's entry to the last force leaving the span."""
    return float((span_m + forces.offsets_m.max()) / speed_m_s)


# --- the track held at the abutments (docs/physics.md, "The track held at the abutments") ---

#: The track's foundation modulus over the deck (N/m per m) that the held track's transfer
#: takes when the layer is rigid (no ``ballast_coupling``): the paper's optimum, Eq. 26, and
#: ``ballast_coupling``'s default.
HELD_LAYER_PA = 490.49e6
#: ... and its damping (N s/m per m): ``ballast_coupling``'s default (the paper's optimum).
HELD_LAYER_PAS = 14.50e6
#: Length of the held track's approach rail, in decay lengths ``1 / beta`` on the embankment:
#: a force there sends ``e^-9`` (1.2e-4) of itself onto the deck.
HELD_EXTENT = 9.0


def decay_per_m(EI_Nm2: float, k_Pa: float) -> float:
    """``beta = (k / 4 EI)^(1/4)`` (1/m) of a beam on a Winkler foundation."""
    return (k_Pa / (4.0 * EI_Nm2)) ** 0.25


def junction_share(
    a_m: np.ndarray, EI_Nm2: float, k_load_Pa: float, k_other_Pa: float
) -> np.ndarray:
    """Share of a unit force at distance ``a >= 0`` from the junction of two semi-infinite
    foundations under one continuous infinite beam that the *other* foundation carries.

    The beam (bending stiffness ``EI``) lies on ``k_load`` on the force's side and on
    ``k_other`` beyond the junction, both on rigid ground.  On the force's side the deflection is
    Hetenyi's infinite-beam solution ``P beta / 2k e^(-beta |y|) (cos beta y + sin beta |y|)``
    plus the two decaying free solutions ``e^(-beta x) (A cos + B sin)``, beyond it the other
    side's two ``e^(beta' x) (C cos + D sin)``; w and its first three derivatives are continuous
    at the junction (four equations, four unknowns), and the share is ``k_other int w``.  With
    equal foundations it is ``e^(-beta a) cos(beta a) / 2``.
    """
    a = np.atleast_1d(np.asarray(a_m, float))
    b1, b2 = decay_per_m(EI_Nm2, k_load_Pa), decay_per_m(EI_Nm2, k_other_Pa)
    mu1 = -b1 * (1 + 1j)  # decaying into the force's side, x > 0
    mu2 = b2 * (1 + 1j)  # decaying into the other side, x < 0
    nu = b1 * (1 - 1j)  # the infinite-beam solution left of the force, x < a
    n = np.arange(4)
    # unknowns (Re, Im) of alpha (force's side) and gamma (other side):
    # Re[alpha mu1^n] - Re[gamma mu2^n] = -G^(n)(0)
    mat = np.zeros((4, 4))
    mat[:, 0], mat[:, 1] = (mu1**n).real, -(mu1**n).imag
    mat[:, 2], mat[:, 3] = -(mu2**n).real, (mu2**n).imag
    # G(x) = b1 / (2 k1) Re[(1 - i) e^(-nu a) e^(nu x)] per unit force, x < a
    g = (b1 / (2.0 * k_load_Pa)) * ((1 - 1j) * np.exp(-nu * a)[:, None] * nu ** n[None, :]).real
    sol = np.linalg.solve(mat, -g.T).T  # (len(a), 4)
    gamma = sol[:, 2] + 1j * sol[:, 3]
    return k_other_Pa * (gamma / mu2).real


def junction_end_stiffness(EI_Nm2: float, k_deck_Pa: float, k_ground_Pa: float) -> float:
    """Force per metre of settlement (N/m) with which the held track resists the deck's end.

    The deck under its part of the track settles by ``delta`` against the embankment (rigid
    ground): the beam follows ``delta`` far on the deck and 0 far on the embankment, the decaying
    solutions of each side matched at the junction as in :func:`junction_share`, and the
    layer's pull on the deck is ``k_deck int (w - delta)``.  Equal foundations:
    ``k / (4 beta)`` (Hetenyi).
    """
    b1, b2 = decay_per_m(EI_Nm2, k_deck_Pa), decay_per_m(EI_Nm2, k_ground_Pa)
    mu1, mu2 = -b1 * (1 + 1j), b2 * (1 + 1j)
    n = np.arange(4)
    mat = np.zeros((4, 4))
    mat[:, 0], mat[:, 1] = (mu1**n).real, -(mu1**n).imag
    mat[:, 2], mat[:, 3] = -(mu2**n).real, (mu2**n).imag
    rhs = np.array([-1.0, 0.0, 0.0, 0.0])  # delta = 1 on the deck's side
    sol = np.linalg.solve(mat, rhs)
    alpha = sol[0] + 1j * sol[1]
    return float(-k_deck_Pa * (-alpha / mu1).real)
