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
from pipeline.physics.trains import HELD_EXTENT, HELD_LAYER_PA, HELD_LAYER_PAS, decay_per_m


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
    track_held : bool
        The track runs on onto the embankment and is held there
        (docs/physics.md, "The track held at the abutments"): the rail is its own beam on the
        layer over the deck (the layer's values, or the paper's with a rigid layer) and on the
        embankment over each approach, continuous over the deck's ends, so a force near an end
        reaches the bearing as the track passes it and the track resists the end's settlement;
        on rigid supports a force near an end is partly carried into the embankment.  Needs
        ``track``.
    embankment_Pa, embankment_Pas : float
        The held track's foundation on the approaches: modulus (N/m per m) and damping
        (N s/m per m).
    """

    grid: Grid
    bridge: Beam
    track: Beam | None = None
    layer_kf_Pa: float = math.inf
    layer_cf_Pas: float = 0.0
    bridge_zeta: float = 0.0
    bearing_compliance_m_N: float = 0.0
    k_theta_Nm_rad: float = 0.0
    track_held: bool = False
    embankment_Pa: float = HELD_LAYER_PA
    embankment_Pas: float = HELD_LAYER_PAS

    @property
    def is_held(self) -> bool:
        """True when the held track is assembled: a held track and its properties, on rigid or
        elastic supports."""
        return self.track_held and self.track is not None

    @property
    def held_layer(self) -> tuple[float, float, float, float]:
        """The held track's foundations ``(k_deck, c_deck, k_ground, c_ground)`` (N/m per m,
        N s/m per m): the layer's over the deck, or with a rigid layer the paper's ballast
        (:data:`HELD_LAYER_PA`, :data:`HELD_LAYER_PAS`); on the embankment ``embankment_Pa``
        and ``embankment_Pas``."""
        if self.has_layer:
            kf, cf = self.layer_kf_Pa, self.layer_cf_Pas
        else:
            kf, cf = HELD_LAYER_PA, HELD_LAYER_PAS
        return kf, cf, self.embankment_Pa, self.embankment_Pas

    def load_x_m(self) -> np.ndarray:
        """Positions (m) of the nodes the train loads: the grid's, and with the held track also
        the approach rail's, :data:`HELD_EXTENT` decay lengths on the embankment beyond each
        end (the last pinned to the ground)."""
        x = self.grid.x_nodes
        if not self.is_held:
            return x
        n_a = held_approach_nodes(self)
        h = self.grid.h
        return np.concatenate([h * np.arange(-n_a, 0), x, x[-1] + h * np.arange(1, n_a + 1)])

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
    load_x_m : numpy.ndarray or None
        Positions (m) of the nodes ``load_dofs`` lists, when they are not the grid's (the held
        track's approach rails, :meth:`StructureSpec.load_x_m`).
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    grid: Grid
    bridge_dofs: np.ndarray
    load_dofs: np.ndarray
    notes: dict[str, float] = field(default_factory=dict)
    load_x_m: np.ndarray | None = None

    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom."""
        return self.M.shape[0]

    def load_matrix(self) -> np.ndarray:
        """``(n_dofs, N + 1)`` matrix mapping nodal forces on the grid (or on the nodes of
        ``load_x_m``) to the loaded DOFs."""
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
    if spec.track is not None and not spec.has_layer and not spec.is_held:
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
    if spec.is_held:
        return _assemble_held(spec, mb, cb, kb, bridge_dofs, notes)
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


def held_approach_nodes(spec: StructureSpec) -> int:
    """Number of approach-rail cells beyond each deck end for the held track:
    :data:`HELD_EXTENT` decay lengths ``1 / beta`` of the rail on the embankment."""
    assert spec.track is not None
    beta = decay_per_m(spec.track.EI_Nm2, spec.embankment_Pa)
    return max(2, math.ceil(HELD_EXTENT / beta / spec.grid.h))


def _assemble_held(
    spec: StructureSpec,
    mb: np.ndarray,
    cb: np.ndarray,
    kb: np.ndarray,
    bridge_dofs: np.ndarray,
    notes: dict[str, float],
) -> System:
    """The deck on its bearings under a track held at the abutments.

    The rail is one beam on the grid's spacing from ``n_a`` cells before the deck to ``n_a``
    after it (its far ends pinned to the ground, where a force loads nothing), on a Kelvin layer
    to the deck's nodes over the span and to the ground over the approaches, each cell's layer
    in its consistent form (the junction at the deck's end falls between cells).  Its nodes are
    its own degrees of freedom everywhere, the deck's ends included: the deck's end settles on
    its bearing, the track over it is held by the embankment.  Every block is a positive
    semi-definite form.
    """
    assert spec.track is not None
    grid = spec.grid
    h, n = grid.h, grid.n_intervals
    n_a = held_approach_nodes(spec)
    n_ext = n + 2 * n_a  # intervals of the rail
    rail_grid = Grid(n_ext * h, n_ext)
    kr = bending_stiffness(rail_grid, spec.track.EI_Nm2)  # pinned at its far ends
    nb, nr = kb.shape[0], n_ext - 1
    n_dofs = nb + nr
    kf, cf, ke, ce = spec.held_layer
    # rail node e (0 .. n_ext) sits at x = (e - n_a) h; e = 1 .. n_ext - 1 are degrees of freedom
    e_deck = n_a + np.arange(n + 1)  # rail nodes over the deck's nodes 0 .. N
    rail = nb + np.arange(nr)

    def layer(k_deck: float, k_ground: float) -> np.ndarray:
        # per cell, the foundation's energy k/2 int (w_r - w_b)^2 with w linear in the cell:
        # h/6 [[2, 1], [1, 2]], i.e. h (I + h^2/6 D2), which cancels the leading h^2 error of
        # D4 at the rail's short wavelengths (1/beta is about h; docs/physics.md, "The track
        # held at the abutments")
        w_r = np.zeros((n_ext + 1, n_dofs))  # the rail's displacement at its nodes
        w_r[np.arange(1, n_ext), rail] = 1.0
        w_b = np.zeros((n_ext + 1, n_dofs))  # the deck's under them (0: ground, rigid support)
        moving = bridge_dofs >= 0
        w_b[e_deck[moving], bridge_dofs[moving]] = 1.0
        cells = np.arange(n_ext)
        on_deck = ((cells >= n_a) & (cells < n_a + n))[:, None]
        lo = w_r[cells] - on_deck * w_b[cells]  # each cell's relative settlement at its ends
        hi = w_r[cells + 1] - on_deck * w_b[cells + 1]
        k_cell = np.where(on_deck[:, 0], k_deck, k_ground) * h / 6.0
        # sum over cells of k [lo; hi]^T [[2, 1], [1, 2]] [lo; hi]
        k_lo, k_hi = k_cell[:, None] * lo, k_cell[:, None] * hi
        cross = lo.T @ k_hi
        return 2.0 * (lo.T @ k_lo + hi.T @ k_hi) + cross + cross.T

    def embed(block: np.ndarray, at: np.ndarray) -> np.ndarray:
        out = np.zeros((n_dofs, n_dofs))
        out[np.ix_(at, at)] = block
        return out

    deck = np.arange(nb)
    m = embed(mb, deck) + embed(np.eye(nr) * spec.track.mass_kg_m * h, rail)
    k = embed(kb, deck) + embed(kr, rail) + layer(kf, ke)
    c = embed(cb, deck) + layer(cf, ce)
    load_dofs = np.full(n_ext + 1, -1)
    load_dofs[1:-1] = rail
    notes = {**notes, "held_approach_m": n_a * h}
    return System(m, c, k, grid, bridge_dofs, load_dofs, notes, spec.load_x_m())


def natural_frequencies(system: System, count: int | None = None) -> np.ndarray:
    """Undamped natural frequencies (Hz) of an assembled system, ascending."""
    n = system.n_dofs if count is None else min(count, system.n_dofs)
    w2 = scipy.linalg.eigh(system.K, system.M, eigvals_only=True, subset_by_index=[0, n - 1])
    return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
