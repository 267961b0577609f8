"""The complex modal form of a first-order system ``z' = A z + G u``: what the exact solver
(pipeline/physics/lti.py) integrates mode by mode, built three ways (a dense eigensolution, the
real modes of classically damped systems, the sine-basis decoupling of
pipeline/physics/sine_basis.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pipeline.physics.assembly import System


@dataclass
class ModalForm:
    """Complex modal form of ``z' = A z + G u``, one representative per conjugate pair.

    Attributes
    ----------
    lam : numpy.ndarray
        Continuous eigenvalues kept (imaginary part >= 0) (1/s).
    b : numpy.ndarray
        Modal input rows ``(n_kept, n_in)``.
    weight : numpy.ndarray
        2 for a conjugate pair, 1 for a real eigenvalue.
    v : numpy.ndarray
        Eigenvectors of the kept modes, ``(n_states, n_kept)``.
    cond : float
        Condition number of the full eigenvector matrix.
    residual : numpy.ndarray, optional
        ``(n_states, n_in)`` static response of the modes left out, when only some were
        computed (pipeline/physics/modal_below.py); None when every mode is in the form.
    """

    lam: np.ndarray
    b: np.ndarray
    weight: np.ndarray
    v: np.ndarray
    cond: float
    residual: np.ndarray | None = None

    @classmethod
    def from_state(cls, a: np.ndarray, g: np.ndarray) -> ModalForm:
        """Diagonalize ``A`` (LAPACK ``geev`` returns conjugate pairs, positive part first)."""
        lam, v = scipy.linalg.eig(a, check_finite=False)
        v_inv = scipy.linalg.inv(v, check_finite=False)
        b_all = v_inv @ g
        keep = lam.imag >= 0
        cond = float(np.abs(v).sum(axis=0).max() * np.abs(v_inv).sum(axis=0).max())
        weight = np.where(lam.imag[keep] > 0, 2.0, 1.0)
        return cls(lam[keep], b_all[keep], weight, v[:, keep], cond)

    @classmethod
    def from_system(cls, system: System) -> ModalForm | None:
        """The modal form from the real modes when the damping is classical, else ``None``.

        ``C M^-1 K = K M^-1 C`` (Caughey and O'Kelly, 1965) makes the undamped modes
        ``phi`` diagonalize C; each mode ``q'' + 2 zeta w q' + w^2 q = phi^T f`` then gives
        the pair ``lam = -zeta w +- w sqrt(zeta^2 - 1)`` with input ``1 / (lam1 - lam2)``.
        A critically damped mode (defective) returns ``None``.
        """
        m, c, k = system.M, system.C, system.K
        minv = np.diag(1.0 / np.diag(m)) if np.count_nonzero(m - np.diag(np.diag(m))) == 0 else None
        if minv is None:
            return None
        lhs, rhs = c @ minv @ k, k @ minv @ c
        if np.abs(lhs - rhs).max() > 1e-9 * max(np.abs(lhs).max(), 1e-300):
            return None
        w2, phi = scipy.linalg.eigh(k, m)
        w = np.sqrt(np.maximum(w2, 0.0))
        zeta = np.einsum("ij,ik,kj->j", phi, c, phi) / (2.0 * w)
        disc = zeta**2 - 1.0
        if np.any(np.abs(disc) < 1e-8):
            return None
        root = np.sqrt(disc.astype(complex))
        lam1 = w * (-zeta + np.where(disc < 0, root, root.real))
        lam2 = w * (-zeta - np.where(disc < 0, root, root.real))
        modal_in = phi.T @ system.load_matrix()
        under = disc < 0
        lam = np.concatenate([lam1[under], lam1[~under], lam2[~under]])
        scale = 1.0 / (lam1 - lam2)
        scale = np.concatenate([scale[under], scale[~under], -scale[~under]])
        shapes = np.concatenate([phi[:, under], phi[:, ~under], phi[:, ~under]], axis=1)
        b = np.concatenate([modal_in[under], modal_in[~under], modal_in[~under]]) * scale[:, None]
        weight = np.concatenate([np.full(under.sum(), 2.0), np.ones(2 * (~under).sum())])
        v = np.vstack([shapes, shapes * lam[None, :]])
        return cls(lam, b.astype(complex), weight, v.astype(complex), 1.0)

    def damping_ratios(self) -> np.ndarray:
        """Damping ratio ``-Re(lam) / |lam|`` of each kept mode."""
        return -self.lam.real / np.abs(self.lam)
