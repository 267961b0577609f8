"""The paper's error measures, and what the laser noise alone would give.

``obj`` (Eq. 25): the normalised integral of the absolute difference,
``sum |w_e - w_s| / sum |w_e|`` (uniform samples, so the ``dt`` cancel).  Eq. 19 is an
uncentred cosine similarity (the paper calls it a rank correlation; it is not one):
``x_s . x_m / (|x_s| |x_m|)``.
"""

from __future__ import annotations

import numpy as np


def error_eq25(measured: np.ndarray, simulated: np.ndarray) -> float:
    """``sum |w_e - w_s| / sum |w_e|`` over the finite samples."""
    ok = np.isfinite(measured) & np.isfinite(simulated)
    return float(np.abs(measured[ok] - simulated[ok]).sum() / np.abs(measured[ok]).sum())


def cosine_eq19(measured: np.ndarray, simulated: np.ndarray) -> float:
    """The paper's Eq. 19: ``x_s . x_m / (|x_s| |x_m|)``."""
    ok = np.isfinite(measured) & np.isfinite(simulated)
    a, b = measured[ok], simulated[ok]
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def noise_floor(measured: np.ndarray, noise_std: float) -> float:
    """The Eq. 25 error a perfect model would leave with Gaussian noise of ``noise_std``:
    ``E|e| = sigma sqrt(2 / pi)`` per sample, over ``sum |w_e|``."""
    ok = np.isfinite(measured)
    return float(ok.sum() * noise_std * np.sqrt(2 / np.pi) / np.abs(measured[ok]).sum())
