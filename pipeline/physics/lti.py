"""Exact time integration of the linear time-invariant system under a known load.

``M x'' + C x' + K x = B u(t)`` is written in first-order form ``z' = A z + G u`` and
discretized once with a first-order hold on ``u`` (the load is linear between samples), which
is exact for a piecewise-linear input whatever the stiffness:

    z_{k+1} = Phi z_k + (Gamma1 - Gamma2) u_k + Gamma2 u_{k+1}

(Franklin, Powell and Workman, *Digital Control of Dynamic Systems*, 3rd ed., section 6.3).
Two equivalent forms are kept:

* ``modal``: the complex eigen-decomposition of the non-classically damped ``A``; each mode is
  a scalar first-order recursion run as an IIR filter, and conjugate pairs are computed once;
* ``expm``: the block matrix exponential of ``[[A dt, G dt, 0], [0, 0, I], [0, 0, 0]]``, stepped
  densely; robust when the eigenvectors are ill-conditioned (a defective, critically damped
  mode).

``method="auto"`` takes the modal form unless its eigenvector matrix is ill-conditioned.
:func:`simulate_ivp` integrates the continuous problem with :func:`scipy.integrate.solve_ivp`
(RK45, Radau ...) as a verification and benchmark baseline only.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.signal
import scipy.sparse

from pipeline.blas import one_blas_thread
from pipeline.physics.assembly import System
from pipeline.physics.modal_below import modes_below
from pipeline.physics.modal_form import ModalForm
from pipeline.physics.sine_basis import from_sine_basis
from pipeline.physics.trains import Kinks

#: Largest eigenvector condition number the modal form accepts under ``method="auto"``.
MODAL_COND_LIMIT = 1e8


def state_matrices(system: System) -> tuple[np.ndarray, np.ndarray]:
    """First-order ``A`` (1/s) and the input matrix ``G`` for nodal grid forces (per kg)."""
    n = system.n_dofs
    minv_k = np.linalg.solve(system.M, system.K)
    minv_c = np.linalg.solve(system.M, system.C)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv_k, -minv_c]])
    g = np.vstack(
        [np.zeros((n, system.load_dofs.size)), np.linalg.solve(system.M, system.load_matrix())]
    )
    return a, g


def _foh_weights(lam: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``exp(lam dt)`` and the hold integrals ``phi1 = int_0^dt e^{lam s} ds`` and
    ``phi2 = int_0^dt e^{lam (dt - s)} s / dt ds``, with series where ``|lam dt|`` is small."""
    z = lam * dt
    e = np.exp(z)
    small = np.abs(z) < 1e-3
    zs = np.where(small, 1.0, z)
    phi1 = np.where(small, dt * (1 + z / 2 + z**2 / 6 + z**3 / 24), (e - 1) / zs * dt)
    phi2 = np.where(small, dt * (0.5 + z / 6 + z**2 / 24 + z**3 / 120), (e - 1 - z) / zs**2 * dt)
    return e, phi1, phi2


def _series(z: np.ndarray, coeff: list[float]) -> np.ndarray:
    out = np.zeros_like(z)
    for c in reversed(coeff):
        out = out * z + c
    return out


_SERIES_TERMS = 10
_J_COEFF = [1.0 / (math.factorial(n) * (n + 2)) for n in range(_SERIES_TERMS)]
#: series of H = int_0^a e^{lam r} dr - J(lam, a) = a sum (lam a)^n / (n! (n+1) (n+2))
_H_COEFF = [1.0 / (math.factorial(n) * (n + 1) * (n + 2)) for n in range(_SERIES_TERMS)]


def _ramp_integral(lam: np.ndarray, length: np.ndarray) -> np.ndarray:
    """``J = (1/L) int_0^L r e^{lam r} dr``, with its series where ``|lam L|`` is small."""
    lam, length = np.broadcast_arrays(lam, length)
    z = lam * length
    out = np.empty(z.shape, dtype=complex)
    small = np.abs(z) < 0.05
    big = ~small
    zb = z[big]
    out[big] = (np.exp(zb) * (zb - 1) + 1) / (zb * lam[big])
    out[small] = length[small] * _series(z[small], _J_COEFF)
    return out


def tent_integral(lam: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
    """``int_0^dt e^{lam (dt - s)} T(s) ds`` for the unit tent T that rises linearly from 0 at
    ``s = 0`` to 1 at ``s = a`` and falls back to 0 at ``s = dt``."""
    lam, a = np.broadcast_arrays(lam, a)
    b = dt - a
    za = lam * a
    h = np.empty(za.shape, dtype=complex)
    small = np.abs(za) < 0.05
    big = ~small
    h[big] = np.expm1(za[big]) / lam[big]
    h[small] = a[small] * _series(za[small], _H_COEFF)
    h[big] -= _ramp_integral(lam[big], a[big])
    return np.exp(lam * b) * h + _ramp_integral(lam, b)


def kink_weight(lam: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
    """``int_0^dt e^{lam (dt - s)} G(s, a) ds`` with G the response of a unit slope change
    at ``s = a`` after the chord is removed: ``G = -s (dt - a) / dt`` before ``a``,
    ``-a (dt - s) / dt`` after.

    Closed form ``[(e^{lam (dt - a)} - e^{lam dt}) (dt - a) + expm1(lam (dt - a)) a] / (dt lam^2)``,
    accurate to about ``eps / |lam dt|``; modes with ``|lam dt| < 1e-3`` take the series of
    :func:`tent_integral`.

    Parameters
    ----------
    lam : numpy.ndarray
        ``(n_modes, 1)`` eigenvalues (1/s).
    a : numpy.ndarray
        ``(1, n_kinks)`` times of the bends after the step's start (s).
    dt : float
        Step (s).
    """
    lam, a = np.broadcast_arrays(lam, a)
    out = np.empty(lam.shape, dtype=complex)
    slow = np.abs(lam[:, 0]) * dt < 1e-3
    fast = ~slow
    lf, af = lam[fast], a[fast]
    # e^{lam (dt - a)} - e^{lam dt}: as a difference where e^{lam a} is small (no cancellation,
    # no overflow of expm1(-lam a) for the stiff layer modes), else through expm1
    decayed = lf.real * af < -1.0
    first = np.empty(lf.shape, dtype=complex)
    first[decayed] = np.exp(lf[decayed] * (dt - af[decayed])) - np.exp(lf[decayed] * dt)
    keep = ~decayed
    first[keep] = np.exp(lf[keep] * dt) * np.expm1(-lf[keep] * af[keep])
    out[fast] = (first * (dt - af) + np.expm1(lf * (dt - af)) * af) / (dt * lf**2)
    if slow.any():
        ls, as_ = lam[slow], a[slow]
        out[slow] = -as_ * (dt - as_) / dt * tent_integral(ls, as_, dt)
    return out


class ExactSolver:
    """Exact first-order-hold solver for an assembled system, discretized once.

    Parameters
    ----------
    system : System
        The assembled structure.
    method : {"auto", "modal", "expm"}
        Which exact form to use (see the module docstring).
    f_max_Hz : float, optional
        Integrate only the modes up to this frequency (Hz) ...
    gain_rtol : float
        ... and whose static gain to an output is at least this fraction of the largest; the
        others respond statically, ``-c v_j b_j / lam_j`` (the mode-acceleration method; Craig
        and Kurdila, *Fundamentals of Structural Dynamics*, 2006, section 13.4): exact at zero
        frequency, with an error of order ``(f_load / f_j)^2`` of their small static share.
        Both default to exact (every mode integrated).
    """

    @one_blas_thread
    def __init__(
        self,
        system: System,
        method: str = "auto",
        f_max_Hz: float | None = None,
        gain_rtol: float = 0.0,
    ) -> None:
        if method not in ("auto", "modal", "expm"):
            raise ValueError(f"method must be 'auto', 'modal' or 'expm', got {method!r}")
        for name in ("M", "C", "K"):
            if not np.all(np.isfinite(getattr(system, name))):
                raise ValueError(f"the assembled {name} matrix has non-finite entries")
        if f_max_Hz is not None and not f_max_Hz > 0:
            raise ValueError(f"f_max_Hz must be > 0, got {f_max_Hz!r}")
        if not 0.0 <= gain_rtol < 1.0:
            raise ValueError(f"gain_rtol must be in [0, 1), got {gain_rtol!r}")
        self.system = system
        self.modal: ModalForm | None = None
        if method in ("auto", "modal"):
            self.modal = (
                from_sine_basis(system)
                or ModalForm.from_system(system)
                or (f_max_Hz is not None and modes_below(system, *self.state, f_max_Hz))
                or ModalForm.from_state(*self.state)
            )
            if method == "auto" and self.modal.cond > MODAL_COND_LIMIT:
                self.modal = None
        self.f_max_Hz = f_max_Hz
        self.gain_rtol = gain_rtol
        self.method = "modal" if self.modal is not None else "expm"
        self._expm_cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @functools.cached_property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The first-order ``(A, G)`` of :func:`state_matrices`."""
        return state_matrices(self.system)

    def output_matrix(self, x_m: np.ndarray) -> np.ndarray:
        """``(n_out, n_states)`` matrix giving the bridge deflection at ``x_m`` (m)."""
        c = self.system.output_matrix(x_m)
        return np.hstack([c, np.zeros_like(c)])

    @one_blas_thread
    def run(
        self, u: np.ndarray, dt: float, c_out: np.ndarray, kinks: Kinks | None = None
    ) -> np.ndarray:
        """Response ``c_out z_k`` to nodal forces ``u`` sampled every ``dt``, from rest.

        Parameters
        ----------
        u : numpy.ndarray or scipy.sparse array
            ``(N + 1, T)`` nodal grid forces (N) at ``t_k = t_0 + k dt``; the state is at rest
            at ``t_0`` and the load is linear between samples (plus ``kinks``).
        dt : float
            Sample interval (s).
        c_out : numpy.ndarray
            ``(n_out, n_states)`` output matrix.
        kinks : Kinks, optional
            Bends of the nodal histories between samples (moving forces crossing nodes); the
            modal form integrates them exactly, so the response to moving point forces is exact
            at any sample rate.  The ``expm`` form ignores them (first-order hold only).

        Returns
        -------
        numpy.ndarray
            ``(n_out, T)`` outputs.
        """
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        if self.modal is not None:
            return self._run_modal(u, dt, c_out, kinks)
        return self._run_expm(u, dt, c_out)

    def _kink_forcing(self, group: np.ndarray, kinks: Kinks, dt: float, n_t: int) -> np.ndarray:
        """Modal input ``(len(group), T)`` that the bends add to each step's update."""
        m = self.modal
        assert m is not None
        b_nodes = np.zeros((len(group), m.b.shape[1] + 4), dtype=complex)
        b_nodes[:, 2:-2] = m.b[group]
        j = kinks.node + 2
        wk = kinks.weights.T
        pattern = wk[0] * b_nodes[:, j - 1] + wk[1] * b_nodes[:, j] + wk[2] * b_nodes[:, j + 1]
        weight = kink_weight(m.lam[group][:, None], kinks.offset_s[None, :], dt)
        values = pattern * kinks.slope_N_s[None, :] * weight
        order = np.argsort(kinks.step, kind="stable")
        steps = kinks.step[order]
        starts = np.flatnonzero(np.r_[True, steps[1:] != steps[:-1]])
        out = np.zeros((len(group), n_t), dtype=complex)
        out[:, steps[starts]] = np.add.reduceat(values[:, order], starts, axis=1)
        return out

    def _run_modal(
        self, u: np.ndarray, dt: float, c_out: np.ndarray, kinks: Kinks | None
    ) -> np.ndarray:
        m = self.modal
        assert m is not None
        c_modal = (c_out @ m.v) * m.weight
        # modes the outputs cannot see (antisymmetric ones at midspan) are exactly zero there
        seen = np.abs(c_modal).max(axis=0) > 1e-13 * np.abs(c_modal).max()
        gain = np.abs(c_modal).max(axis=0) * np.abs(m.b).max(axis=1) / np.abs(m.lam)
        static = seen & (gain < self.gain_rtol * gain.max())
        if self.f_max_Hz is not None:
            static |= seen & (np.abs(m.lam) > 2 * np.pi * self.f_max_Hz)
        seen = np.flatnonzero(seen & ~static)
        sparse = scipy.sparse.issparse(u)
        if sparse:
            u_t = u.T.tocsr()
        else:
            active = np.flatnonzero(np.abs(u).max(axis=1) > 0)
            ua = u[active]
        y = np.zeros((c_out.shape[0], u.shape[1]))
        is_real = m.lam[seen].imag == 0
        for group, real in ((seen[~is_real], False), (seen[is_real], True)):
            if len(group) == 0:
                continue
            e, phi1, phi2 = _foh_weights(m.lam[group], dt)
            b = m.b[group] if sparse else m.b[np.ix_(group, active)]
            cs = c_modal[:, group]
            if real:
                e, phi1, phi2, b, cs = e.real, phi1.real, phi2.real, b.real, cs.real
            if sparse:
                forcing = (u_t @ b.T).T if real else (u_t @ b.real.T).T + 1j * (u_t @ b.imag.T).T
            elif real:
                forcing = b @ ua
            else:
                forcing = (b.real @ ua) + 1j * (b.imag @ ua)
            drive = np.zeros_like(forcing)
            drive[:, 1:] = phi2[:, None] * forcing[:, 1:] + (phi1 - phi2)[:, None] * forcing[:, :-1]
            if kinks is not None and len(kinks.step):
                extra = self._kink_forcing(group, kinks, dt, u.shape[1])
                drive[:, 1:] += extra[:, :-1].real if real else extra[:, :-1]
            z = np.empty_like(drive)
            for j in range(len(group)):
                z[j] = scipy.signal.lfilter([1.0], [1.0, -e[j]], drive[j])
            y += cs.real @ z.real - (0.0 if real else cs.imag @ z.imag)
        if static.any():
            d = -((c_modal[:, static] / m.lam[static]) @ m.b[static]).real
            y += (u.T @ d.T).T if sparse else d @ u
        if m.residual is not None:
            d = c_out @ m.residual
            y += (u.T @ d.T).T if sparse else d @ u
        return y

    def _discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if dt not in self._expm_cache:
            a, g = self.state
            ns, ni = g.shape
            big = np.zeros((ns + 2 * ni, ns + 2 * ni))
            big[:ns, :ns] = a * dt
            big[:ns, ns : ns + ni] = g * dt
            big[ns : ns + ni, ns + ni :] = np.eye(ni)
            ex = scipy.linalg.expm(big)
            phi = ex[:ns, :ns]
            gamma1 = ex[:ns, ns : ns + ni]
            gamma2 = ex[:ns, ns + ni :]
            self._expm_cache[dt] = (phi, gamma1 - gamma2, gamma2)
        return self._expm_cache[dt]

    def _run_expm(self, u: np.ndarray, dt: float, c_out: np.ndarray) -> np.ndarray:
        phi, g0, g1 = self._discrete(dt)
        if scipy.sparse.issparse(u):
            u = u.toarray()
        drive = g0 @ u[:, :-1] + g1 @ u[:, 1:]
        z = np.zeros(phi.shape[0])
        states = np.empty((phi.shape[0], u.shape[1]))
        states[:, 0] = z
        for k in range(u.shape[1] - 1):
            z = phi @ z + drive[:, k]
            states[:, k + 1] = z
        return c_out @ states


def simulate_ivp(
    system: System,
    load: Callable[[float], np.ndarray],
    t_eval: np.ndarray,
    c_out: np.ndarray,
    *,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-9,
) -> tuple[np.ndarray, object]:
    """Reference path: integrate the continuous system with :func:`scipy.integrate.solve_ivp`.

    Parameters
    ----------
    system : System
        The assembled structure.
    load : callable
        ``load(t)`` returns the ``(N + 1,)`` nodal grid forces (N) at time ``t`` (s).
    t_eval : numpy.ndarray
        Output times (s); the state is at rest at ``t_eval[0]``.
    c_out : numpy.ndarray
        ``(n_out, n_states)`` output matrix.
    method, rtol, atol
        Passed to :func:`scipy.integrate.solve_ivp`.

    Returns
    -------
    y : numpy.ndarray
        ``(n_out, len(t_eval))`` outputs.
    result : scipy.integrate.OdeResult
        The solver's result (``nfev`` etc.).
    """
    a, g = state_matrices(system)

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        return a @ z + g @ load(t)

    kwargs = {"jac": a} if method in ("Radau", "BDF", "LSODA") else {}
    res = scipy.integrate.solve_ivp(
        rhs,
        (float(t_eval[0]), float(t_eval[-1])),
        np.zeros(a.shape[0]),
        method=method,
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        **kwargs,
    )
    if not res.success:
        raise RuntimeError(f"solve_ivp({method}) failed: {res.message}")
    return c_out @ res.y, res
