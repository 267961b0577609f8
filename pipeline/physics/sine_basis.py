"""A fast modal form: the sine-basis decoupling of uniform pinned beams.

On the ghost-node grid the pinned beam's ``D4`` is diagonalized exactly by the discrete sine
transform (fd.py), and so are lumped masses, Rayleigh damping and a uniform layer between
two beams on the same grid.  The non-classically damped TTBI then splits into one
``2 n_beams``-state system per wavenumber, so its complex eigen-decomposition costs
``N`` eigenproblems of 4 x 4 instead of one of ``4 N`` x ``4 N`` (Meirovitch, *Principles and
Techniques of Vibrations*, 1997, section 7.4 for the decoupling of commuting operators).
Whether a system decouples is checked on its matrices, not assumed; elastic bearings and
rotational restraints do not, and fall back to the dense forms of :mod:`lti`.
"""

from __future__ import annotations

import numpy as np

from pipeline.physics.assembly import System
from pipeline.physics.modal_form import ModalForm

#: Relative size of the coupling between wavenumbers below which a system counts as decoupled.
DECOUPLED_RTOL = 1e-10


def sine_matrix(n_intervals: int) -> np.ndarray:
    """Orthonormal, symmetric DST-I matrix ``sqrt(2/N) sin(pi j n / N)``, j, n = 1 .. N-1."""
    j = np.arange(1, n_intervals)
    return np.sqrt(2.0 / n_intervals) * np.sin(np.pi * np.outer(j, j) / n_intervals)


def sine_blocks(system: System) -> tuple[np.ndarray, ...] | None:
    """Per-wavenumber ``(M, C, K)`` blocks ``(N - 1, n_beams, n_beams)`` and the transform,
    or ``None`` when the system does not decouple in the sine basis."""
    n_int = system.grid.n_interior
    n = system.n_dofs
    if n % n_int or system.bridge_dofs[0] >= 0 or system.bridge_dofs[-1] >= 0:
        return None
    n_beams = n // n_int
    s = sine_matrix(system.grid.n_intervals)
    t = np.kron(np.eye(n_beams), s)
    same = np.kron(np.ones((n_beams, n_beams)), np.eye(n_int)).astype(bool)
    blocks = []
    for a in (system.M, system.C, system.K):
        at = t.T @ a @ t
        scale = max(np.abs(at).max(), 1e-300)
        if np.abs(np.where(same, 0.0, at)).max() > DECOUPLED_RTOL * scale:
            return None
        blocks.append(at.reshape(n_beams, n_int, n_beams, n_int).diagonal(axis1=1, axis2=3))
    # (n_beams, n_beams, n_int) -> (n_int, n_beams, n_beams)
    m, c, k = (np.moveaxis(b, -1, 0) for b in blocks)
    return m, c, k, t


def from_sine_basis(system: System) -> ModalForm | None:
    """The complex modal form through the sine-basis decoupling, or ``None`` if it does not
    apply (see the module docstring)."""
    parts = sine_blocks(system)
    if parts is None:
        return None
    m, c, k, t = parts
    n_int, nb, _ = m.shape
    minv = np.linalg.inv(m)
    a = np.zeros((n_int, 2 * nb, 2 * nb))
    a[:, :nb, nb:] = np.eye(nb)
    a[:, nb:, :nb] = -minv @ k
    a[:, nb:, nb:] = -minv @ c
    lam, vb = np.linalg.eig(a)
    vb_inv = np.linalg.inv(vb)
    # transformed load: q'' rows get M_i^-1 (T^T L)[beam rows of wavenumber i]
    tl = (t.T @ system.load_matrix()).reshape(nb, n_int, -1).transpose(1, 0, 2)
    g = np.concatenate([np.zeros_like(tl), minv @ tl], axis=1)  # (n_int, 2 nb, n_nodes)
    b = (vb_inv @ g).reshape(n_int * 2 * nb, -1)
    # eigenvectors in the original state coordinates z = [T q; T q']
    n = system.n_dofs
    v = np.zeros((2 * n, n_int, 2 * nb), dtype=complex)
    t_cols = t.reshape(n, nb, n_int)  # column (beam, wavenumber)
    for half in range(2):
        rows = slice(half * n, (half + 1) * n)
        # v[rows, i, mode] = sum_beam T[:, (beam, i)] V_i[half * nb + beam, mode]
        v[rows] = np.einsum("rbi,ibk->rik", t_cols, vb[:, half * nb : (half + 1) * nb, :])
    lam = lam.reshape(-1)
    v = v.reshape(2 * n, -1)
    keep = lam.imag >= 0
    weight = np.where(lam.imag[keep] > 0, 2.0, 1.0)
    cond = float(
        (np.abs(vb).sum(axis=1).max(axis=1) * np.abs(vb_inv).sum(axis=1).max(axis=1)).max()
    )
    return ModalForm(lam[keep], b[keep].astype(complex), weight, v[:, keep], cond)
