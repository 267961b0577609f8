"""The modes below a frequency of a large non-classically damped system, without its full
eigensolution: what the truncated exact solver (pipeline/physics/lti.py, ``f_max_Hz``)
integrates, the rest of the response taken statically.

The first-order ``A = [[0, I], [-M^-1 K, -M^-1 C]]`` of a system with symmetric ``M``, ``C``,
``K`` is self-adjoint in the indefinite form ``B = [[K, 0], [0, -M]]``: ``B A = [[0, K], [K, C]]``
is symmetric, so ``B z`` is a left eigenvector of ``A`` wherever ``z`` is a right one, and the
right eigenvectors are ``B``-orthogonal (``z_i^T B z_j = 0`` for ``lam_i != lam_j``; Tisseur and
Meerbergen, SIAM Review 43, 2001, section 3.4).  The modes of smallest ``|lam|`` come from a
shift-invert Arnoldi iteration at 0 (ARPACK through :func:`scipy.sparse.linalg.eigs`), their
inputs from the projection ``P^-1 Z^T B G`` with ``P = Z^T B Z`` (diagonal but for degenerate
clusters, which the small solve handles), and everything else responds statically:
``-A^-1 G - sum_kept (-z_j b_j / lam_j)``, exact at zero frequency (the mode-acceleration
method of the solver's other truncated modes).  The response then equals the full modal form's
with every mode above ``f_max`` static, to the eigensolver's accuracy
(tests/physics/test_modal_below.py).

On the held track (220 degrees of freedom) it costs about a fifth of the dense eigensolution.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse.linalg

from pipeline.physics.assembly import System
from pipeline.physics.modal_form import ModalForm

#: Below this many states the dense eigensolution is as fast.
MIN_STATES = 200
#: Modes asked of the Arnoldi iteration first (grown until the cutoff is passed).
FIRST_K = 64
#: Modes asked beyond those the last system of the same size had below the cutoff.
MARGIN_K = 6
#: The modes asked last time, by number of states (a first guess only: the result is the same
#: whatever it is, the iteration grows until the cutoff is passed).
_ENOUGH: dict[int, int] = {}
#: Convergence tolerance of the Arnoldi iteration (relative, on 1 / lam).
ARNOLDI_TOL = 1e-12


def _smallest(a_lu, n_states: int, omega_max: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Eigenpairs of smallest ``|lam|`` until one exceeds ``omega_max`` (None when that takes
    nearly every mode: then the dense solution is the better one)."""
    op = scipy.sparse.linalg.LinearOperator(
        (n_states, n_states), matvec=lambda x: scipy.linalg.lu_solve(a_lu, x), dtype=float
    )
    v0 = np.linspace(1.0, 2.0, n_states)  # deterministic start: a run is reproducible
    k = _ENOUGH.get(n_states, FIRST_K)
    while k < n_states // 2:
        mu, z = scipy.sparse.linalg.eigs(op, k=k, which="LM", tol=ARNOLDI_TOL, v0=v0)
        lam = 1.0 / mu
        if np.abs(lam).max() > omega_max:
            _ENOUGH[n_states] = int(np.count_nonzero(np.abs(lam) <= omega_max)) + MARGIN_K
            return lam, z
        k = int(1.5 * k)
    return None


def _closed_under_conjugation(lam: np.ndarray, z: np.ndarray):
    """One representative per conjugate pair (imaginary part > 0) and the real modes, whatever
    half of a pair the iteration returned at its edge."""
    scale = np.abs(lam).max()
    real = np.abs(lam.imag) <= 1e-12 * scale
    pos = ~real & (lam.imag > 0)
    neg = ~real & (lam.imag < 0)
    reps_lam = list(lam[pos])
    reps_z = [z[:, pos]]
    for j in np.flatnonzero(neg):
        if not np.any(np.abs(lam[pos] - np.conj(lam[j])) <= 1e-9 * scale):
            reps_lam.append(np.conj(lam[j]))
            reps_z.append(np.conj(z[:, [j]]))
    lam_c = np.asarray(reps_lam, dtype=complex)
    z_c = np.hstack(reps_z) if reps_z else np.zeros((z.shape[0], 0), complex)
    return lam_c, z_c, lam[real].real.astype(complex), z[:, real].real.astype(complex)


def modes_below(system: System, a: np.ndarray, g: np.ndarray, f_max_Hz: float) -> ModalForm | None:
    """The modal form of ``z' = A z + G u`` (``A``, ``G`` of
    :func:`pipeline.physics.lti.state_matrices` for ``system``) with every mode up to
    ``f_max_Hz`` (Hz, on ``|lam|``) and the static remainder in ``ModalForm.residual``; None
    where the system is small, the modes below ``f_max_Hz`` are nearly all of them, or the
    vectors found are not independent (then the dense form decides)."""
    n = system.n_dofs
    if 2 * n < MIN_STATES:
        return None
    a_lu = scipy.linalg.lu_factor(a, check_finite=False)
    found = _smallest(a_lu, 2 * n, 2 * np.pi * f_max_Hz)
    if found is None:
        return None
    lam_c, z_c, lam_r, z_r = _closed_under_conjugation(*found)
    lam_all = np.concatenate([lam_c, np.conj(lam_c), lam_r])
    z_all = np.hstack([z_c, np.conj(z_c), z_r])
    x, v = z_all[:n], z_all[n:]
    # B z = [K x; -M v]: the left eigenvectors, so P = Z^T B Z and Z^T B G = -v^T L
    p = x.T @ system.K @ x - v.T @ system.M @ v
    try:
        b_all = np.linalg.solve(p, -(v.T @ system.load_matrix()))
        left = np.linalg.solve(p, np.hstack([(system.K @ x).T, -(system.M @ v).T]))
    except np.linalg.LinAlgError:
        # the vectors found are not independent: no partial form, the dense one decides (a
        # nearly dependent set passes here and fails on ModalForm.cond)
        return None
    kept = len(lam_c)
    keep = np.r_[np.arange(kept), 2 * kept + np.arange(len(lam_r))]
    static_all = -scipy.linalg.lu_solve(a_lu, g, check_finite=False)
    residual = static_all + (z_all / lam_all[None, :] @ b_all).real
    cond = float(np.abs(z_all).sum(axis=0).max() * np.abs(left).sum(axis=0).max())
    weight = np.r_[np.full(kept, 2.0), np.ones(len(lam_r))]
    return ModalForm(lam_all[keep], b_all[keep], weight, z_all[:, keep], cond, residual=residual)
