"""Reference-based covariance-driven stochastic subspace identification (SSI-COV).

Output correlations up to lag 2i, the block Toeplitz matrix, its SVD, and the shift invariance
of the observability matrix give the poles of every model order (Peeters and De Roeck, "Reference-
based stochastic subspace identification for output-only modal analysis", MSSP 13(6), 1999).
The record is cut into ``n_blocks`` blocks whose correlations average to the full record's; the
same identification on each block gives the scatter from which the standard deviations of the
mean come (the sample-covariance route of Reynders, Pintelon and De Roeck, MSSP 22(4), 2008).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal


class OMAError(ValueError):
    """Records that cannot give modes; the message names the channel or the parameter."""


def block_correlations(y: np.ndarray, refs: np.ndarray, max_lag: int, n_blocks: int) -> np.ndarray:
    """``(n_blocks, max_lag + 1, n_ch, r)``: per block, ``R_k = E[y_{t+k} y_ref,t^T]``.

    Each block's correlations use its own samples only (the last ``max_lag`` samples of a block
    start lags that end in the next one), so the blocks are independent estimates.
    """
    n_ch, n = y.shape
    size = n // n_blocks
    if size <= 2 * max_lag:
        raise OMAError(f"blocks of {size} samples are too short for lags up to {max_lag}")
    out = np.empty((n_blocks, max_lag + 1, n_ch, len(refs)))
    for b in range(n_blocks):
        seg = y[:, b * size : (b + 1) * size]
        ref = seg[refs]
        m = size - max_lag
        for k in range(max_lag + 1):
            out[b, k] = seg[:, k : k + m] @ ref[:, :m].T / m
    return out


def toeplitz(r: np.ndarray, i: int) -> np.ndarray:
    """Block Toeplitz ``T_{1|i}``: block (p, q) is ``R_{i + p - q}`` (``(n_ch i) x (r i)``)."""
    n_ch, ref = r.shape[1], r.shape[2]
    t = np.empty((n_ch * i, ref * i))
    for p in range(i):
        for q in range(i):
            t[p * n_ch : (p + 1) * n_ch, q * ref : (q + 1) * ref] = r[i + p - q]
    return t


@dataclass
class Poles:
    """Poles of one model order: continuous eigenvalues (1/s) and mode shapes at the sensors."""

    order: int
    lam: np.ndarray
    shapes: np.ndarray

    @property
    def f_Hz(self) -> np.ndarray:
        """Natural frequencies (Hz)."""
        return np.abs(self.lam) / (2 * np.pi)

    @property
    def zeta(self) -> np.ndarray:
        """Damping ratios."""
        return -self.lam.real / np.abs(self.lam)


def leading_svd(t: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` largest singular values of ``t`` and their left singular vectors, from the
    eigenvectors of ``t t^T`` (a fraction of a full SVD's cost; the values used, far above
    ``sqrt(eps)`` times the largest, keep their precision)."""
    m = t.shape[0]
    k = min(k, m)
    w, v = scipy.linalg.eigh(t @ t.T, subset_by_index=[m - k, m - 1], driver="evr")
    return v[:, ::-1], np.sqrt(np.maximum(w[::-1], 0.0))


def poles_from_svd(u: np.ndarray, s: np.ndarray, n_ch: int, order: int, fs: float) -> Poles:
    """Poles of one order from the Toeplitz SVD (shift invariance of the observability matrix)."""
    o = u[:, :order] * np.sqrt(s[:order])
    a = np.linalg.lstsq(o[:-n_ch], o[n_ch:], rcond=None)[0]
    c = o[:n_ch]
    mu, psi = np.linalg.eig(a)
    keep = mu.imag > 0  # one of each conjugate pair; real poles are not modes
    lam = np.log(mu[keep]) * fs
    return Poles(order, lam, c @ psi[:, keep])


def preprocess(
    y: np.ndarray,
    fs: float,
    *,
    band_Hz: tuple[float, float] | None = (0.3, 40.0),
    decimate: int = 1,
) -> tuple[np.ndarray, float]:
    """Detrend, band-pass (4th-order Butterworth, zero phase) and decimate each channel."""
    y = scipy.signal.detrend(np.asarray(y, dtype=float), axis=1)
    if band_Hz is not None:
        lo, hi = band_Hz
        nyq = fs / 2
        if not 0 <= lo < hi:
            raise OMAError(f"band_Hz must be (low, high) with 0 <= low < high, got {band_Hz}")
        hi = min(hi, 0.95 * nyq)
        sos = (
            scipy.signal.butter(4, [lo, hi], "bandpass", fs=fs, output="sos")
            if lo > 0
            else scipy.signal.butter(4, hi, "lowpass", fs=fs, output="sos")
        )
        y = scipy.signal.sosfiltfilt(sos, y, axis=1)
    if decimate > 1:
        y = scipy.signal.decimate(y, decimate, axis=1, zero_phase=True)
        fs = fs / decimate
    return y, fs


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion of two (complex) shapes."""
    return float(np.abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real))


def mpc(phi: np.ndarray) -> float:
    """Modal phase collinearity (1 for a real, classically damped shape; Pappa et al. 1993)."""
    re, im = phi.real, phi.imag
    sxx, syy, sxy = re @ re, im @ im, re @ im
    if sxx + syy == 0:
        return 0.0
    nu = (syy - sxx) / (2 * sxy) if sxy != 0 else np.inf
    if not np.isfinite(nu):
        return 1.0 if min(sxx, syy) == 0 else float(((sxx - syy) / (sxx + syy)) ** 2)
    return float(((sxx - syy) ** 2 + 4 * sxy**2) / (sxx + syy) ** 2)


def mpd(phi: np.ndarray) -> float:
    """Mean phase deviation (rad) from the best-fitting straight line in the complex plane."""
    a = np.column_stack([phi.real, phi.imag])
    _, _, vt = np.linalg.svd(a, full_matrices=False)
    v = vt[0]
    w = np.abs(phi)
    dev = np.arccos(np.clip(np.abs(a @ v) / np.maximum(w, 1e-300), -1, 1))
    return float((w * dev).sum() / w.sum())


def real_shape(phi: np.ndarray) -> np.ndarray:
    """The shape rotated to its best real form, largest absolute value +1."""
    a = np.column_stack([phi.real, phi.imag])
    _, _, vt = np.linalg.svd(a, full_matrices=False)
    angle = np.arctan2(vt[0, 1], vt[0, 0])
    r = (phi * np.exp(-1j * angle)).real
    k = int(np.argmax(np.abs(r)))
    return r / r[k]
