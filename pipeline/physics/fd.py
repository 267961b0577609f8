"""Finite-difference operators for pinned-pinned Euler-Bernoulli beams.

The pinned ends are imposed through ghost nodes (``w_0 = 0``, ``w_{-1} = -w_1``), which makes
the fourth-derivative matrix the square of the Dirichlet second difference, with first row
``[5, -4, 1]`` and interior rows ``[1, -4, 6, -4, 1]`` over ``h^4``.  Its eigenvectors are
exactly ``sin(n pi x / L)`` with eigenvalues ``16 sin^4(n pi h / 2L) / h^4`` (second-order
accurate).  The paper's Appendix matrix (Eq. 30) is not used: it is first-order only.

References
----------
.. [1] R. J. LeVeque, *Finite Difference Methods for Ordinary and Partial Differential
   Equations*, SIAM, 2007, ch. 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    """A uniform grid of ``n_intervals`` cells over a span.

    Parameters
    ----------
    span_m : float
        Span L (m).
    n_intervals : int
        Number of intervals N; the grid has N + 1 nodes, N - 1 of them interior.
    """

    span_m: float
    n_intervals: int

    def __post_init__(self) -> None:
        if not self.span_m > 0:
            raise ValueError(f"span_m must be > 0, got {self.span_m!r}")
        if self.n_intervals < 4:
            raise ValueError(f"n_intervals must be >= 4, got {self.n_intervals!r}")

    @classmethod
    def from_dx(cls, span_m: float, dx_m: float) -> Grid:
        """The grid whose whole number of intervals gives the spacing nearest ``dx_m``.

        A span that is not a multiple of ``dx_m`` (19.85 m at 0.5 m) gets the nearest whole
        number of intervals (40, h = 0.49625 m); read the spacing used from :attr:`h`.
        """
        if not dx_m > 0:
            raise ValueError(f"dx_m must be > 0, got {dx_m!r}")
        return cls(span_m, max(4, round(span_m / dx_m)))

    @property
    def h(self) -> float:
        """Node spacing (m)."""
        return self.span_m / self.n_intervals

    @property
    def n_interior(self) -> int:
        """Number of interior nodes, N - 1."""
        return self.n_intervals - 1

    @property
    def x_nodes(self) -> np.ndarray:
        """Positions of all N + 1 nodes, supports included (m)."""
        return np.linspace(0.0, self.span_m, self.n_intervals + 1)

    @property
    def x_interior(self) -> np.ndarray:
        """Positions of the interior nodes (m)."""
        return self.x_nodes[1:-1]


def second_difference(n_nodes: int) -> np.ndarray:
    """Second-difference rows ``[1, -2, 1]`` at the ``n_nodes - 2`` inner nodes (unscaled).

    Returns an ``(n_nodes - 2, n_nodes)`` matrix acting on all node values.
    """
    d2 = np.zeros((n_nodes - 2, n_nodes))
    i = np.arange(n_nodes - 2)
    d2[i, i] = 1.0
    d2[i, i + 1] = -2.0
    d2[i, i + 2] = 1.0
    return d2


def d4_pinned(n_intervals: int, h: float) -> np.ndarray:
    """The pinned-pinned fourth-derivative matrix on the interior nodes (1/m^4).

    Parameters
    ----------
    n_intervals : int
        Number of intervals N; the matrix is ``(N - 1) x (N - 1)``.
    h : float
        Node spacing (m).
    """
    n = n_intervals - 1
    t = second_difference(n + 2)[:, 1:-1]
    return (t @ t) / h**4


def d4_eigenvalues(n_intervals: int, h: float, modes: np.ndarray | int) -> np.ndarray:
    """Exact eigenvalues ``16 sin^4(n pi / 2N) / h^4`` of :func:`d4_pinned` (1/m^4)."""
    n = np.asarray(modes, dtype=float)
    return 16.0 * np.sin(n * np.pi / (2 * n_intervals)) ** 4 / h**4


def bending_stiffness(
    grid: Grid,
    EI_Nm2: float,
    *,
    free_supports: bool = False,
    k_theta_Nm_rad: float = 0.0,
) -> np.ndarray:
    """Nodal bending stiffness matrix (N/m) of a beam on the grid, from its bending energy.

    The energy ``EI/2 int w''^2 dx`` is summed with the trapezoid rule over the node
    curvatures, the end curvatures through ghost nodes that are condensed out (they carry no
    mass).  A rotational spring ``k_theta`` at each support adds ``k_theta/2 w'(end)^2``.
    With ``k_theta = 0`` the condensed ghosts give zero end moment (pinned) and, on the
    interior nodes, exactly ``EI h D4``; ``k_theta -> inf`` gives the clamped stencil
    ``[7, -4, 1]``.

    Parameters
    ----------
    grid : Grid
        The grid.
    EI_Nm2 : float
        Bending stiffness EI (N m^2).
    free_supports : bool
        If True the two support displacements are degrees of freedom (for bearing springs) and
        the matrix is ``(N + 1) x (N + 1)`` over all nodes; else ``(N - 1) x (N - 1)`` over the
        interior nodes with the supports fixed.
    k_theta_Nm_rad : float
        Rotational stiffness at each support (N m/rad), 0 for pinned.

    Returns
    -------
    numpy.ndarray
        Symmetric positive (semi-)definite stiffness matrix.
    """
    h, n_nodes = grid.h, grid.n_intervals + 1
    if k_theta_Nm_rad < 0:
        raise ValueError(f"k_theta_Nm_rad must be >= 0, got {k_theta_Nm_rad!r}")
    # unknowns: ghost left, nodes 0..N, ghost right
    d2 = second_difference(n_nodes + 2)
    weights = np.full(n_nodes, h)
    weights[[0, -1]] = h / 2.0
    energy = EI_Nm2 / h**4 * (d2.T * weights) @ d2
    if k_theta_Nm_rad > 0:
        slope = np.zeros((2, n_nodes + 2))
        slope[0, [0, 2]] = [-1.0, 1.0]
        slope[1, [-3, -1]] = [-1.0, 1.0]
        energy += k_theta_Nm_rad / (2.0 * h) ** 2 * slope.T @ slope
    ghosts = [0, n_nodes + 1]
    keep = list(range(1, n_nodes + 1)) if free_supports else list(range(2, n_nodes))
    k_gg = energy[np.ix_(ghosts, ghosts)]
    k_gk = energy[np.ix_(ghosts, keep)]
    k = energy[np.ix_(keep, keep)] - k_gk.T @ np.linalg.solve(k_gg, k_gk)
    return 0.5 * (k + k.T)
