"""Mass, damping and stiffness of the bare bridge beam and of the two-beam TTBI.

Equations (docs/physics.md, w positive up; the paper's Eqs. 2, 8, 11-12 corrected):

    m_b w_b'' + EI_b w_b'''' = + k_f (w_r - w_b) + c_f (w_r' - w_b')
    m_r w_r'' + EI_r w_r'''' = - k_f (w_r - w_b) - c_f (w_r' - w_b') + f(x, t)

discretized on one grid for both beams as nodal equations (each equation per unit length
multiplied by h): lumped masses ``m h``, stiffness ``EI h D4`` and a layer block
``h [[+k, -k], [-k, +k]]`` that is positive semi-definite.  A point force enters its nodes as
a force (per unit length: ``P / h``).  Without a layer the track is rigidly bonded to the
bridge: one beam with the summed mass and bending stiffness.  With a layer the track rests on
the deck's ends (its end displacements are the bridge's support displacements, pinned in
rotation), as it does with a rigid layer: with elastic bearings it settles with them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg

from pipeline.physics.fd import Grid, bending_stiffness, d4_eigenvalues


@dataclass(frozen=True)
class Beam:
    """A uniform Euler-Bernoulli beam: mass per length (kg/m), bending stiffness (N m^2)."""

    mass_kg_m: float
    EI_Nm2: float

    def __post_init__(self) -> None:
        if not self.mass_kg_m > 0:
            raise ValueError(f"mass_kg_m must be > 0, got {self.mass_kg_m!r}")
        if not self.EI_Nm2 > 0:
            raise ValueError(f"EI_Nm2 must be > 0, got {self.EI_Nm2!r}")


@dataclass(frozen=True)
class StructureSpec:
    """What the structure is; :func:`assemble` turns it into matrices.

    Effects change a spec with :func:`dataclasses.replace`, so the built-in structural effects
    commute.

    Parameters
    ----------
    grid : Grid
        Spatial grid, shared by bridge and track.
    bridge : Beam
        The bridge beam (deck, ballast and everything that moves with it).
    track : Beam or None
        Rails, when the campaign gives them.
    layer_kf_Pa, layer_cf_Pas : float
        Stiffness (N/m per m) and damping (N s/m per m) of the ballast layer between track and
        bridge; ``inf`` stiffness is the rigid layer (track merged into the bridge).
    bridge_zeta : float
        Rayleigh damping ratio of the bridge at its first and third modes, those of the bridge as
        assembled (with elastic bearings the third may be a mode with large bearing motion).
    bearing_compliance_m_N : float
        Vertical compliance of each support (m/N); 0 for rigid supports.
    k_theta_Nm_rad : float
        Rotational restraint at each support (N m/rad); 0 for pinned.
    """

    grid: Grid
    bridge: Beam
    track: Beam | None = None
    layer_kf_Pa: float = math.inf
    layer_cf_Pas: float = 0.0
    bridge_zeta: float = 0.0
    bearing_compliance_m_N: float = 0.0
    k_theta_Nm_rad: float = 0.0

    @property
    def has_layer(self) -> bool:
        """True when the track is a separate beam on a finite layer (an infinite stiffness or an
        infinite damping bonds it rigidly to the bridge)."""
        return (
            self.track is not None
            and math.isfinite(self.layer_kf_Pa)
            and math.isfinite(self.layer_cf_Pas)
        )

    def with_(self, **changes: object) -> StructureSpec:
        """A copy with the given fields changed."""
        return replace(self, **changes)


@dataclass
class System:
    """Assembled second-order system ``M x'' + C x' + K x = f``.

    Attributes
    ----------
    M, C, K : numpy.ndarray
        Mass (kg), damping (N s/m) and stiffness (N/m) matrices over the degrees of freedom.
    grid : Grid
        The grid.
    bridge_dofs : numpy.ndarray
        For every grid node 0..N the bridge degree of freedom, or -1 where it is fixed.
    load_dofs : numpy.ndarray
        For every grid node the degree of freedom the train loads (the track when there is a
        layer, else the bridge), or -1 where it is fixed.  At the supports the track's and the
        bridge's degrees of freedom are the same.
    notes : dict
        Derived values worth reporting (Rayleigh coefficients, spacing used).
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    grid: Grid
    bridge_dofs: np.ndarray
    load_dofs: np.ndarray
    notes: dict[str, float] = field(default_factory=dict)

    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom."""
        return self.M.shape[0]

    def load_matrix(self) -> np.ndarray:
        """``(n_dofs, N + 1)`` matrix mapping nodal forces on the grid to the loaded DOFs."""
        return _selection(self.load_dofs, self.n_dofs)

    def output_matrix(self, x_m: np.ndarray) -> np.ndarray:
        """``(len(x_m), n_dofs)`` matrix giving the bridge deflection at ``x_m`` (linear
        interpolation between nodes)."""
        return (
            _interpolation(self.grid, np.atleast_1d(np.asarray(x_m, float)))
            @ _selection(self.bridge_dofs, self.n_dofs).T
        )

    def is_symmetric(self, rtol: float = 1e-12) -> bool:
        """True when M, C and K are symmetric to ``rtol`` of their largest entry."""
        return all(
            np.abs(a - a.T).max() <= rtol * max(np.abs(a).max(), 1e-300)
            for a in (self.M, self.C, self.K)
        )


def _selection(dofs: np.ndarray, n_dofs: int) -> np.ndarray:
    s = np.zeros((n_dofs, len(dofs)))
    on = dofs >= 0
    s[dofs[on], np.flatnonzero(on)] = 1.0
    return s


def _interpolation(grid: Grid, x_m: np.ndarray) -> np.ndarray:
    if np.any((x_m < 0) | (x_m > grid.span_m)):
        raise ValueError(f"output positions must lie in [0, {grid.span_m}] m, got {x_m.tolist()}")
    s = x_m / grid.h
    i = np.clip(np.floor(s).astype(int), 0, grid.n_intervals - 1)
    frac = s - i
    out = np.zeros((len(x_m), grid.n_intervals + 1))
    rows = np.arange(len(x_m))
    out[rows, i] = 1.0 - frac
    out[rows, i + 1] += frac
    return out


def beam_matrices(
    grid: Grid, beam: Beam, *, free_supports: bool = False, k_theta_Nm_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Lumped mass (kg) and bending stiffness (N/m) of one beam on the grid.

    With ``free_supports`` the support nodes are degrees of freedom and carry half a cell of
    mass each.
    """
    k = bending_stiffness(
        grid, beam.EI_Nm2, free_supports=free_supports, k_theta_Nm_rad=k_theta_Nm_rad
    )
    m = np.full(k.shape[0], beam.mass_kg_m * grid.h)
    if free_supports:
        m[[0, -1]] *= 0.5
    return np.diag(m), k


def rayleigh_coefficients(omega1: float, omega3: float, zeta: float) -> tuple[float, float]:
    """Rayleigh ``C = a M + b K`` with damping ratio ``zeta`` at ``omega1`` and ``omega3``.

    Returns ``(a, b)`` in 1/s and s (Chopra, *Dynamics of Structures*, section 11.4).
    """
    a = 2.0 * zeta * omega1 * omega3 / (omega1 + omega3)
    b = 2.0 * zeta / (omega1 + omega3)
    return a, b


def assemble(spec: StructureSpec) -> System:
    """Assemble M, C and K for a structure spec.

    Bridge degrees of freedom come first (interior nodes, plus the supports when the bearings
    are elastic), then the track's interior nodes when there is a layer.  The track's end nodes
    are the bridge's supports (fixed, or the bearings' degrees of freedom), so the rail rests on
    the deck's ends there, carries half a cell of its mass onto them and passes the load on the
    support node to the bearing; the layer, whose compression is zero at those nodes, couples
    the interior nodes.  The stiffness stays a sum of positive semi-definite forms.

    Parameters
    ----------
    spec : StructureSpec
        The structure.

    Returns
    -------
    System
        The matrices (kg, N s/m, N/m) and the degree-of-freedom maps.
    """
    grid = spec.grid
    bridge = spec.bridge
    if spec.track is not None and not spec.has_layer:
        bridge = Beam(bridge.mass_kg_m + spec.track.mass_kg_m, bridge.EI_Nm2 + spec.track.EI_Nm2)
    free = spec.bearing_compliance_m_N > 0
    mb, kb = beam_matrices(grid, bridge, free_supports=free, k_theta_Nm_rad=spec.k_theta_Nm_rad)
    if free:
        spring = 1.0 / spec.bearing_compliance_m_N
        kb[0, 0] += spring
        kb[-1, -1] += spring
    n_nodes = grid.n_intervals + 1
    bridge_dofs = np.full(n_nodes, -1)
    if free:
        bridge_dofs[:] = np.arange(n_nodes)
    else:
        bridge_dofs[1:-1] = np.arange(grid.n_interior)
    notes: dict[str, float] = {"h_m": grid.h, "n_intervals": float(grid.n_intervals)}
    cb = np.zeros_like(kb)
    if spec.bridge_zeta > 0:
        if free or spec.k_theta_Nm_rad > 0:
            w2 = scipy.linalg.eigh(kb, mb, eigvals_only=True, subset_by_index=[0, 2])
        else:  # pinned uniform beam: the grid's sine modes (fd.py), exactly
            w2 = (
                bridge.EI_Nm2
                / bridge.mass_kg_m
                * d4_eigenvalues(grid.n_intervals, grid.h, np.arange(1, 4))
            )
        w = np.sqrt(w2)
        a, b = rayleigh_coefficients(w[0], w[2], spec.bridge_zeta)
        cb = a * mb + b * kb
        notes.update(rayleigh_a_1_s=a, rayleigh_b_s=b)
    if not spec.has_layer:
        return System(mb, cb, kb, grid, bridge_dofs, bridge_dofs.copy(), notes)

    assert spec.track is not None
    # The rail rests on the deck's ends: its end nodes are the bridge's support degrees of
    # freedom (free with elastic bearings, fixed with rigid ones), its interior nodes its own.
    # There the layer's compression is zero by construction, so it couples the interior only,
    # and the approach ramp's share of each axle loads the support node.
    mr, kr = beam_matrices(grid, spec.track, free_supports=True)
    nb, nr = kb.shape[0], grid.n_interior
    track_dofs = np.empty(n_nodes, dtype=int)
    track_dofs[[0, -1]] = bridge_dofs[[0, -1]]
    track_dofs[1:-1] = nb + np.arange(nr)
    n = nb + nr
    track = _selection(track_dofs, n)  # (n, N + 1): grid nodes -> degrees of freedom
    couple = np.zeros((nb, nr))
    couple[bridge_dofs[1:-1], np.arange(nr)] = grid.h
    layer_b = np.diag(couple.sum(axis=1))
    layer_r = np.eye(nr) * grid.h

    def layer(value: float) -> np.ndarray:
        return value * np.block([[layer_b, -couple], [-couple.T, layer_r]])

    def embed(block: np.ndarray) -> np.ndarray:
        out = np.zeros((n, n))
        out[:nb, :nb] = block
        return out

    m = embed(mb) + track @ mr @ track.T
    k = embed(kb) + track @ kr @ track.T + layer(spec.layer_kf_Pa)
    c = embed(cb) + layer(spec.layer_cf_Pas)
    load_dofs = track_dofs
    return System(m, c, k, grid, bridge_dofs, load_dofs, notes)


def natural_frequencies(system: System, count: int | None = None) -> np.ndarray:
    """Undamped natural frequencies (Hz) of an assembled system, ascending."""
    n = system.n_dofs if count is None else min(count, system.n_dofs)
    w2 = scipy.linalg.eigh(system.K, system.M, eigvals_only=True, subset_by_index=[0, n - 1])
    return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
