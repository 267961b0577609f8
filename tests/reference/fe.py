"""An independent finite-element reference: two Hermite-cubic Euler-Bernoulli beams (bridge and
rail) on a distributed Kelvin-Voigt ballast layer, integrated with Newmark's average
acceleration at a fixed step.

Written from scratch with numpy/scipy; nothing here calls ``pipeline.physics``.  What it shares
with the pipeline is only the problem statement (docs/physics.md) and the geometry
conventions of the load path:

* Bridge: a beam of ``n_elements`` Hermite elements on ``[0, L]``, pinned at both ends, or on
  vertical bearing springs ``k`` per support.  Consistent mass, consistent stiffness.
* Rail: a beam on the same nodes over the span, coupled to the bridge by the layer
  (consistent layer stiffness ``kf int N N^T`` and damping ``cf int N N^T`` between the two
  beams' displacements, the block ``[[+, -], [-, +]]``).  Over each bearing the rail rests on
  the deck's end (its vertical displacement there is the bridge's), and it continues over an
  approach of ``approach_m`` (0.6 m, one sleeper spacing, the length of the pipeline's load
  ramp ``APPROACH_M``) to a sleeper on the abutment where it is pinned.  It is hinged at the
  deck's end (``rail_continuous=False``), so a load on the approach reaches the bearing as a
  linear share over 0.6 m and, on rigid supports, nothing of it reaches the span.
* Damping of the bridge: Rayleigh ``C = a M_b + b K_b`` on the bridge's own matrices (bearing
  springs included), with ``a`` and ``b`` solved so that the first and third modes of the
  COUPLED undamped system have exactly the ratio ``zeta`` (both parts act; the layer's ``cf``
  adds its own, tiny, non-proportional damping).
* Loads: point forces moving at constant speed, entered as Hermite-consistent nodal loads
  ``-P N(x(t))`` on the rail (``contact="rail"``) or on the deck (``contact="bridge"``, the
  rigid-layer load path).  Each contact may carry an unsprung mass (with the convective
  terms, ``m (N^T u'' + 2 v N'^T u' + v^2 N''^T u)``) and a quarter-car body on a spring and a
  dashpot above the contact (the full weight acts at the contact; the body moves about its
  static position).  The bodies' degrees of freedom are condensed at every step and the
  time-varying terms enter the effective matrix as a low-rank update (Woodbury), so the
  constant part is factorised once.
* An optional gap support: a spring under the bridge at ``x_m`` that bears only once the
  deflection there exceeds ``gap_m`` downward (its state chosen at each step).

Everything is SI: m, kg, N, s; w positive up, loads push down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class GapSpring:
    """A support spring that bears only after the deflection exceeds a gap.

    Parameters
    ----------
    x_m : float
        Position along the span (m); must be a node.
    gap_m : float
        Downward deflection (m) at which it starts to bear.
    k_N_m : float
        Its stiffness (N/m) once it bears.
    """

    x_m: float
    gap_m: float = 0.7e-3
    k_N_m: float = 8.0e8


@dataclass(frozen=True)
class Structure:
    """The bridge, the rail and the layer.

    Parameters
    ----------
    span_m, mass_kg_m, EI_Nm2 : float
        Bridge span (m), mass per length (kg/m), bending stiffness (N m^2).
    rail_mass_kg_m, rail_EI_Nm2 : float
        Rail mass per length (kg/m) and bending stiffness (N m^2).
    kf_Pa, cf_Pas : float
        Layer stiffness (N/m per m) and damping (N s/m per m).
    zeta : float
        Rayleigh damping ratio of the coupled system's first and third modes.
    bearing_k_N_m : float
        Vertical stiffness of each bearing (N/m); ``inf`` for pinned supports.
    approach_m : float
        Rail length beyond each support to the abutment sleeper (m); 0: the rail ends at the
        supports.
    rail_continuous : bool
        True: the rail is continuous in slope over the supports (it then restrains the
        bridge's end rotation, see README.md); False: hinged there, so a load on the approach
        reaches the bridge's end as a linear share over ``approach_m``.
    contact : {"rail", "bridge"}
        The beam the contacts load and ride on.  ``"bridge"``: the rigid-layer idealisation
        of the load path (the loads, their masses and bodies act on the deck directly; the
        rail still adds its mass and stiffness through the layer).  See README.md for why the
        moving-mass cases use it.
    n_elements : int
        Elements over the span (even, so that midspan is a node).
    gap : GapSpring or None
        The optional gap support.
    """

    span_m: float = 19.85
    mass_kg_m: float = 28015.0
    EI_Nm2: float = 1.3068e11
    rail_mass_kg_m: float = 20.0
    rail_EI_Nm2: float = 1.7493e6
    kf_Pa: float = 490.49e6
    cf_Pas: float = 14.50e6
    zeta: float = 0.0
    bearing_k_N_m: float = math.inf
    approach_m: float = 0.6
    rail_continuous: bool = False
    contact: str = "rail"
    n_elements: int = 80
    gap: GapSpring | None = None


def hermite(xi: np.ndarray, le: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hermite cubic shape functions on an element and their x-derivatives.

    Parameters
    ----------
    xi : numpy.ndarray
        Local coordinates in [0, 1].
    le : float or numpy.ndarray
        Element length(s) (m).

    Returns
    -------
    n, n1, n2 : numpy.ndarray
        ``xi.shape + (4,)``: values, first and second derivatives (1/m, 1/m^2) of the shape
        functions of ``(w_a, theta_a, w_b, theta_b)``.
    """
    xi = np.asarray(xi, float)
    le = np.broadcast_to(np.asarray(le, float), xi.shape)
    n = np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            le * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            le * (xi**3 - xi**2),
        ],
        axis=-1,
    )
    d1 = np.stack(
        [
            (-6 * xi + 6 * xi**2) / le,
            1 - 4 * xi + 3 * xi**2,
            (6 * xi - 6 * xi**2) / le,
            3 * xi**2 - 2 * xi,
        ],
        axis=-1,
    )
    d2 = np.stack(
        [(-6 + 12 * xi) / le**2, (-4 + 6 * xi) / le, (6 - 12 * xi) / le**2, (6 * xi - 2) / le],
        axis=-1,
    )
    return n, d1, d2


def element_stiffness(EI: float, le: float) -> np.ndarray:
    """Bending stiffness (N/m, N, N m) of a Hermite element of length ``le``."""
    return (
        EI
        / le**3
        * np.array(
            [
                [12, 6 * le, -12, 6 * le],
                [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                [-12, -6 * le, 12, -6 * le],
                [6 * le, 2 * le**2, -6 * le, 4 * le**2],
            ]
        )
    )


def element_mass(m: float, le: float) -> np.ndarray:
    """Consistent mass (kg, kg m, kg m^2) of a Hermite element; also ``int N N^T`` for m = 1."""
    return (
        m
        * le
        / 420
        * np.array(
            [
                [156, 22 * le, 54, -13 * le],
                [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                [54, 13 * le, 156, -22 * le],
                [-13 * le, -3 * le**2, -22 * le, 4 * le**2],
            ]
        )
    )


@dataclass
class Mesh:
    """Degrees of freedom of the assembled model.

    Attributes
    ----------
    n_dofs : int
        Free degrees of freedom.
    bridge_nodes_x : numpy.ndarray
        Bridge node positions (m).
    bridge_w, bridge_t : numpy.ndarray
        Global index of each bridge node's displacement and rotation (-1: fixed).
    rail_x0, rail_le : numpy.ndarray
        Start (m) and length (m) of each rail element, ascending along the track.
    rail_dofs : numpy.ndarray
        ``(n_rail_elements, 4)`` global DOFs ``(w_a, theta_a, w_b, theta_b)`` (-1: fixed).
    span_rail : numpy.ndarray
        Index of the rail element over bridge element e (the layer couples them).
    """

    n_dofs: int
    bridge_nodes_x: np.ndarray
    bridge_w: np.ndarray
    bridge_t: np.ndarray
    rail_x0: np.ndarray
    rail_le: np.ndarray
    rail_dofs: np.ndarray
    span_rail: np.ndarray

    def bridge_dofs(self, e: int) -> np.ndarray:
        """Global DOFs of bridge element ``e``."""
        return np.array(
            [self.bridge_w[e], self.bridge_t[e], self.bridge_w[e + 1], self.bridge_t[e + 1]]
        )


def build_mesh(s: Structure) -> Mesh:
    """Number the free degrees of freedom node by node (bridge and rail interleaved, so that
    the matrices are banded).

    The rail's vertical displacement at each support is the bridge's (it rests on the end of
    the deck).  An approach element from the abutment sleeper (pinned) to the bridge's end is
    hinged there (its own rotation) unless ``rail_continuous``.
    """
    ne = s.n_elements
    xb = np.linspace(0.0, s.span_m, ne + 1)
    pinned = math.isinf(s.bearing_k_N_m)
    a = s.approach_m
    count = 0

    def take() -> int:
        nonlocal count
        count += 1
        return count - 1

    bw, bt = np.full(ne + 1, -1), np.full(ne + 1, -1)
    rw, rt = np.full(ne + 1, -1), np.full(ne + 1, -1)
    hinge = {}
    for i in range(ne + 1):
        end = i in (0, ne)
        if a > 0 and end and not s.rail_continuous:
            hinge[i] = take()  # the approach rail's own rotation at the hinge
        bw[i] = -1 if (end and pinned) else take()
        bt[i] = take()
        rw[i] = bw[i] if end else take()
        rt[i] = take()
    x0 = list(xb[:-1])
    le = [s.span_m / ne] * ne
    dofs = [[rw[e], rt[e], rw[e + 1], rt[e + 1]] for e in range(ne)]
    span_rail = np.arange(ne)
    if a > 0:
        left_t = rt[0] if s.rail_continuous else hinge[0]
        right_t = rt[ne] if s.rail_continuous else hinge[ne]
        start_t, end_t = take(), take()  # rotations at the abutment sleepers (pinned)
        x0 = [-a, *x0, s.span_m]
        le = [a, *le, a]
        dofs = [[-1, start_t, rw[0], left_t], *dofs, [rw[ne], right_t, -1, end_t]]
        span_rail = span_rail + 1
    return Mesh(count, xb, bw, bt, np.array(x0), np.array(le), np.array(dofs), span_rail)


class _Assembler:
    """Collects element matrices into a sparse global matrix."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []

    def add(self, rows: np.ndarray, cols: np.ndarray, block: np.ndarray) -> None:
        r, c = np.meshgrid(rows, cols, indexing="ij")
        ok = (r >= 0) & (c >= 0)
        self.rows.append(r[ok])
        self.cols.append(c[ok])
        self.vals.append(block[ok])

    def matrix(self) -> scipy.sparse.csr_array:
        if not self.rows:
            return scipy.sparse.csr_array((self.n, self.n))
        return scipy.sparse.coo_array(
            (np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))),
            shape=(self.n, self.n),
        ).tocsr()


@dataclass
class Matrices:
    """Assembled sparse matrices of the free DOFs.

    Attributes
    ----------
    M, C, K : scipy.sparse.csr_array
        Mass (kg), damping (N s/m) and stiffness (N/m) of the coupled system.
    Mb, Kb : scipy.sparse.csr_array
        The bridge's own mass and stiffness (bearing springs included): the Rayleigh part.
    rayleigh : tuple of float
        ``(a, b)`` in 1/s and s.
    mesh : Mesh
        The numbering.
    """

    M: scipy.sparse.csr_array
    C: scipy.sparse.csr_array
    K: scipy.sparse.csr_array
    Mb: scipy.sparse.csr_array
    Kb: scipy.sparse.csr_array
    rayleigh: tuple[float, float]
    mesh: Mesh


def assemble(s: Structure) -> Matrices:
    """Mass, damping and stiffness of the coupled bridge-layer-rail system."""
    mesh = build_mesh(s)
    n = mesh.n_dofs
    mb, kb, mr, kr, kl, cl = (_Assembler(n) for _ in range(6))
    le = s.span_m / s.n_elements
    ke_b, me_b = element_stiffness(s.EI_Nm2, le), element_mass(s.mass_kg_m, le)
    unit = element_mass(1.0, le)
    for e in range(s.n_elements):
        db, dr = mesh.bridge_dofs(e), mesh.rail_dofs[mesh.span_rail[e]]
        kb.add(db, db, ke_b)
        mb.add(db, db, me_b)
        for target, value in ((kl, s.kf_Pa), (cl, s.cf_Pas)):
            for r, c, sign in ((db, db, 1), (dr, dr, 1), (db, dr, -1), (dr, db, -1)):
                target.add(r, c, sign * value * unit)
    for dr, ler in zip(mesh.rail_dofs, mesh.rail_le, strict=True):
        kr.add(dr, dr, element_stiffness(s.rail_EI_Nm2, ler))
        mr.add(dr, dr, element_mass(s.rail_mass_kg_m, ler))
    if math.isfinite(s.bearing_k_N_m):
        ends = mesh.bridge_w[[0, s.n_elements]]
        kb.add(ends[:1], ends[:1], np.array([[s.bearing_k_N_m]]))
        kb.add(ends[1:], ends[1:], np.array([[s.bearing_k_N_m]]))
    mb_, kb_ = mb.matrix(), kb.matrix()
    m, k = mb_ + mr.matrix(), kb_ + kr.matrix() + kl.matrix()
    a, b = rayleigh_for_coupled(m, k, mb_, kb_, s.zeta)
    c = a * mb_ + b * kb_ + cl.matrix()
    return Matrices(m.tocsr(), c.tocsr(), k.tocsr(), mb_, kb_, (a, b), mesh)


def rayleigh_for_coupled(m, k, mb, kb, zeta: float) -> tuple[float, float]:
    """``(a, b)`` of ``C = a M_b + b K_b`` giving exactly ``zeta`` at modes 1 and 3 of the
    coupled undamped system ``(K, M)`` (modal projection, diagonal terms)."""
    if zeta <= 0:
        return 0.0, 0.0
    w2, phi = scipy.linalg.eigh(k.toarray(), m.toarray(), subset_by_index=[0, 2])
    rows = []
    for j in (0, 2):
        p = phi[:, j]
        mod_m = p @ (m @ p)
        rows.append([p @ (mb @ p) / mod_m, p @ (kb @ p) / mod_m])
    w = np.sqrt(w2[[0, 2]])
    a, b = np.linalg.solve(np.array(rows), 2 * zeta * w)
    return float(a), float(b)


def natural_modes(mat: Matrices, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Undamped frequencies (Hz) and mass-normalised mode vectors (columns)."""
    w2, phi = scipy.linalg.eigh(mat.K.toarray(), mat.M.toarray(), subset_by_index=[0, count - 1])
    return np.sqrt(np.maximum(w2, 0)) / (2 * np.pi), phi


def complex_damping(mat: Matrices, count: int = 3) -> np.ndarray:
    """Damping ratios ``-Re(lambda) / |lambda|`` of the lowest ``count`` oscillating complex
    modes of the damped system (first-order form)."""
    n = mat.M.shape[0]
    m = mat.M.toarray()
    minv_k = np.linalg.solve(m, mat.K.toarray())
    minv_c = np.linalg.solve(m, mat.C.toarray())
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv_k, -minv_c]])
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 1e-6]
    lam = lam[np.argsort(np.abs(lam))][:count]
    return -lam.real / np.abs(lam)


def bridge_output(mesh: Mesh, x_m: np.ndarray) -> np.ndarray:
    """``(len(x_m), n_dofs)``: the bridge's deflection at ``x_m`` (Hermite interpolation)."""
    x = np.atleast_1d(np.asarray(x_m, float))
    xb = mesh.bridge_nodes_x
    le = xb[1] - xb[0]
    e = np.clip(np.floor(x / le).astype(int), 0, len(xb) - 2)
    n, _, _ = hermite((x - xb[e]) / le, le)
    out = np.zeros((len(x), mesh.n_dofs))
    for i in range(len(x)):
        dofs = mesh.bridge_dofs(e[i])
        on = dofs >= 0
        out[i, dofs[on]] += n[i, on]
    return out


@dataclass(frozen=True)
class Train:
    """Moving contact points.

    Parameters
    ----------
    offsets_m : numpy.ndarray
        Positions behind the train's front (m).
    loads_N : numpy.ndarray
        Weights (N, downward).
    speed_m_s : float
        Speed (m/s), front at x = 0 at ``t = 0``.
    mass_fraction : float
        Unsprung mass at each contact, as a fraction of its load / g.
    sprung_fraction : float
        Sprung body mass at each contact, as a fraction of its load / g.
    body_freq_Hz, body_zeta : float
        The body's frequency on its suspension (Hz) and damping ratio.
    """

    offsets_m: np.ndarray
    loads_N: np.ndarray
    speed_m_s: float
    mass_fraction: float = 0.0
    sprung_fraction: float = 0.0
    body_freq_Hz: float = 1.5
    body_zeta: float = 0.15


def lumped_forces(vehicles: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The paper's junction rule, re-implemented: each vehicle's weight split in halves at its
    front and rear ends; coincident ends add.  Returns offsets (m) and loads (N)."""
    ends = [0.0]
    weights = []
    for v in vehicles:
        for _ in range(int(v.get("repeat", 1))):
            ends.append(ends[-1] + float(v["length_m"]))
            weights.append(1e3 * float(np.sum(v["axle_loads_kN"])))
    loads = np.zeros(len(ends))
    for i, w in enumerate(weights):
        loads[i] += w / 2
        loads[i + 1] += w / 2
    return np.array(ends), loads


def axle_forces(vehicles: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The manifest's real axles: offsets behind the front (m) and loads (N)."""
    offsets, loads, front = [], [], 0.0
    for v in vehicles:
        for _ in range(int(v.get("repeat", 1))):
            offsets += [front + float(x) for x in v["axle_offsets_m"]]
            loads += [1e3 * float(p) for p in v["axle_loads_kN"]]
            front += float(v["length_m"])
    return np.array(offsets), np.array(loads)


class ContactShapes:
    """Global shape vectors at moving contact positions (Hermite, with derivatives) on the
    elements of the loaded beam (the rail, or the bridge)."""

    def __init__(self, mesh: Mesh, beam: str = "rail") -> None:
        self.n_dofs = mesh.n_dofs
        if beam == "rail":
            self.x0, self.le, self.dofs = mesh.rail_x0, mesh.rail_le, mesh.rail_dofs
        elif beam == "bridge":
            xb = mesh.bridge_nodes_x
            self.x0, self.le = xb[:-1], np.diff(xb)
            self.dofs = np.stack([mesh.bridge_dofs(e) for e in range(len(xb) - 1)])
        else:
            raise ValueError(f"contacts ride on 'rail' or 'bridge', not {beam!r}")
        self.start, self.end = self.x0[0], self.x0[-1] + self.le[-1]

    def on(self, x: np.ndarray) -> np.ndarray:
        """True where ``x`` lies on the loaded beam."""
        return (x > self.start) & (x < self.end)

    def dense(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(n_dofs, k)`` matrices N, N', N'' at ``x`` (every x on the beam)."""
        e = np.clip(np.searchsorted(self.x0, x, side="right") - 1, 0, len(self.x0) - 1)
        vals = hermite((x - self.x0[e]) / self.le[e], self.le[e])
        dofs = self.dofs[e]
        ok = dofs >= 0
        cols = np.broadcast_to(np.arange(len(x))[:, None], dofs.shape)[ok]
        out = []
        for v in vals:
            mat = np.zeros((self.n_dofs, len(x)))
            mat[dofs[ok], cols] = v[ok]  # the four DOFs of one element are distinct
            out.append(mat)
        return out[0], out[1], out[2]


@dataclass
class Run:
    """Result of a time integration.

    Attributes
    ----------
    t_s : numpy.ndarray
        Output times (s from the train front at x = 0).
    w_m : numpy.ndarray
        ``(n_out, len(t_s))`` bridge deflection (m, up).
    notes : dict
        Rayleigh coefficients, step, counts.
    """

    t_s: np.ndarray
    w_m: np.ndarray
    notes: dict


NEWMARK_BETA, NEWMARK_GAMMA = 0.25, 0.5


def simulate(
    s: Structure,
    train: Train,
    t_out_s: np.ndarray,
    x_out_m: np.ndarray,
    *,
    dt_s: float = 2e-4,
) -> Run:
    """Bridge deflection at ``x_out_m`` under a train, Newmark average acceleration.

    Parameters
    ----------
    s : Structure
        The structure.
    train : Train
        The contacts (front at x = 0 at t = 0).
    t_out_s : numpy.ndarray
        Uniform output times (s from the front's entry); their spacing must be a whole
        multiple of ``dt_s``.  The structure is at rest before the first contact reaches the
        rail's end; output before that is zero.
    x_out_m : numpy.ndarray
        Output positions on the bridge (m).
    dt_s : float
        Newmark step (s).

    Returns
    -------
    Run
        The deflections.
    """
    mat = assemble(s)
    t_out = np.asarray(t_out_s, float)
    d_out = (t_out[-1] - t_out[0]) / (len(t_out) - 1)
    ratio = d_out / dt_s
    if abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f"output spacing {d_out} s is not a multiple of dt {dt_s} s")
    every = round(ratio)
    t_rest = (min(mat.mesh.rail_x0[0], 0.0) + train.offsets_m.min()) / train.speed_m_s
    k0 = max(0, math.floor((t_rest - t_out[0]) / d_out) - 1)  # last output surely at rest
    t_sim = t_out[k0] + dt_s * np.arange((len(t_out) - 1 - k0) * every + 1)
    c_out = bridge_output(mat.mesh, x_out_m)
    stepper = Stepper(mat, s, train, dt_s)
    w = np.zeros((len(c_out), len(t_out)))
    w[:, k0:] = stepper.run(t_sim, c_out, every)
    notes = {
        "rayleigh_a_1_s": mat.rayleigh[0],
        "rayleigh_b_s": mat.rayleigh[1],
        "dt_s": dt_s,
        "n_dofs": mat.mesh.n_dofs,
        "n_elements": s.n_elements,
        **stepper.notes,
    }
    return Run(t_out, w, notes)


class Stepper:
    """Newmark's average acceleration with moving masses, bodies and a gap spring."""

    def __init__(self, mat: Matrices, s: Structure, train: Train, dt: float) -> None:
        self.mat, self.s, self.train, self.dt = mat, s, train, dt
        b, g = NEWMARK_BETA, NEWMARK_GAMMA
        self.a = (
            1 / (b * dt**2),
            g / (b * dt),
            1 / (b * dt),
            1 / (2 * b) - 1,
            g / b - 1,
            dt * (g / (2 * b) - 1),
        )
        a0, a1 = self.a[0], self.a[1]
        s0 = (mat.K + a1 * mat.C + a0 * mat.M).tocsc()
        self.lu = scipy.sparse.linalg.splu(s0)
        self.shapes = ContactShapes(mat.mesh, s.contact)
        p = train.loads_N
        self.mu = train.mass_fraction * p / GRAVITY_M_S2
        self.mb = train.sprung_fraction * p / GRAVITY_M_S2
        wb = 2 * math.pi * train.body_freq_Hz
        self.ks = self.mb * wb**2
        self.cs = 2 * train.body_zeta * self.mb * wb
        self.riders = bool(np.any(self.mu > 0) or np.any(self.mb > 0))
        self.gap_lu = None
        self.notes: dict = {"gap_steps_bearing": 0}
        if s.gap is not None:
            node = round(s.gap.x_m / (s.span_m / s.n_elements))
            self.gap_dof = mat.mesh.bridge_w[node]
            bump = scipy.sparse.csc_array(
                ([s.gap.k_N_m], ([self.gap_dof], [self.gap_dof])), shape=s0.shape
            )
            self.gap_lu = scipy.sparse.linalg.splu((s0 + bump).tocsc())

    def run(self, t: np.ndarray, c_out: np.ndarray, every: int) -> np.ndarray:
        """Integrate over ``t`` from rest; return the output every ``every`` steps."""
        n = self.mat.mesh.n_dofs
        nc = len(self.train.loads_N)
        u, v, acc = np.zeros(n), np.zeros(n), np.zeros(n)
        z = np.zeros((3, nc))  # bodies' displacement, velocity, acceleration
        out = np.empty((len(c_out), (len(t) - 1) // every + 1))
        out[:, 0] = c_out @ u
        step = self.step if self.riders else self.step_lti
        for k in range(1, len(t)):
            u, v, acc, z = step(t[k], u, v, acc, z)
            if k % every == 0:
                out[:, k // every] = c_out @ u
        return out

    def _predictors(self, u, v, acc):
        a0, a1, a2, a3, a4, a5 = self.a
        return a0 * u + a2 * v + a3 * acc, a1 * u + a4 * v + a5 * acc

    def _update(self, u_new, u, v, acc):
        a0, _, a2, a3, _, _ = self.a
        acc_new = a0 * (u_new - u) - a2 * v - a3 * acc
        v_new = v + self.dt * ((1 - NEWMARK_GAMMA) * acc + NEWMARK_GAMMA * acc_new)
        return v_new, acc_new

    def step_lti(self, tk, u, v, acc, z):
        """One step with forces only (no riders)."""
        pm, pc = self._predictors(u, v, acc)
        rhs = self.mat.M @ pm + self.mat.C @ pc
        tr = self.train
        x = tr.speed_m_s * tk - tr.offsets_m
        on = np.flatnonzero(self.shapes.on(x))
        if len(on):
            rhs -= self.shapes.dense(x[on])[0] @ tr.loads_N[on]
        u_new = self._solve(rhs, None, None)
        return (u_new, *self._update(u_new, u, v, acc), z)

    def step(self, tk, u, v, acc, z):
        """One Newmark step into time ``tk`` with moving masses and bodies (condensed);
        returns the new ``(u, v, a, z)``."""
        a0, a1, a2, a3, a4, a5 = self.a
        tr = self.train
        pm, pc = self._predictors(u, v, acc)
        rhs = self.mat.M @ pm + self.mat.C @ pc
        x = tr.speed_m_s * tk - tr.offsets_m
        on = np.flatnonzero(self.shapes.on(x))
        z_new = np.zeros_like(z)
        if not len(on):
            u_new = self._solve(rhs, None, None)
        else:
            n0, n1, n2 = self.shapes.dense(x[on])
            rhs -= n0 @ tr.loads_N[on]
            vel = tr.speed_m_s
            mu, mb, ks, cs = self.mu[on], self.mb[on], self.ks[on], self.cs[on]
            zm = a0 * z[0, on] + a2 * z[1, on] + a3 * z[2, on]
            zc = a1 * z[0, on] + a4 * z[1, on] + a5 * z[2, on]
            n0pm, n0pc, n1pc = n0.T @ pm, n0.T @ pc, n1.T @ pc
            kap = ks + a1 * cs
            d = kap + a0 * mb
            inv_d = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
            r_z = mb * zm + cs * (zc - n0pc)
            # u-rows' right-hand side: moving masses, suspension damping, condensed bodies
            rhs += n0 @ (mu * (n0pm + 2 * vel * n1pc) + cs * (n0pc - zc) + kap * r_z * inv_d)
            h = (
                n0 * (mu * a0 + kap - kap**2 * inv_d)
                + n1 * (mu * 2 * vel * a1 + cs * vel - kap * cs * vel * inv_d)
                + n2 * (mu * vel**2)
            )
            u_new = self._solve(rhs, n0, h)
            z_new[0, on] = (r_z + kap * (n0.T @ u_new) + cs * vel * (n1.T @ u_new)) * inv_d
        v_new, acc_new = self._update(u_new, u, v, acc)
        zv, za = self._update(z_new[0], z[0], z[1], z[2])
        off = np.ones(z.shape[1], bool)
        off[on] = False
        za[off], zv[off] = 0.0, 0.0
        return u_new, v_new, acc_new, np.stack([z_new[0], zv, za])

    def _solve(self, rhs, U, V):
        """Solve ``(S0 + U V^T) u = rhs`` (Woodbury), with the gap spring's active set.

        The gap spring only adds stiffness, so the step's solution is consistent with exactly
        one state: when the open solution lies beyond the gap, the closed one does too."""
        u = self._woodbury(self.lu, rhs, U, V)
        if self.gap_lu is None or u[self.gap_dof] >= -self.s.gap.gap_m:
            return u
        r1 = rhs.copy()
        r1[self.gap_dof] -= self.s.gap.k_N_m * self.s.gap.gap_m
        self.notes["gap_steps_bearing"] += 1
        return self._woodbury(self.gap_lu, r1, U, V)

    @staticmethod
    def _woodbury(lu, rhs, U, V):
        if U is None:
            return lu.solve(rhs)
        sol = lu.solve(np.column_stack([rhs, U]))
        y, zz = sol[:, 0], sol[:, 1:]
        small = np.eye(U.shape[1]) + V.T @ zz
        return y - zz @ np.linalg.solve(small, V.T @ y)
