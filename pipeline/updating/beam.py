"""EI of the pinned-pinned equivalent beam from identified bending frequencies (the paper's
Eqs. 16-18), on the simulator's own grid so that the updated model reproduces them.

Residuals on the undamped eigenvalues ``lambda = (2 pi f)^2``: ``eps_n = (lambda_n(EI) -
lambda~_n) / lambda~_n``, weighted least squares.  With the FD grid, ``lambda_n(EI) = EI kappa_n /
m`` exactly (``kappa_n`` the ghost-node operator's eigenvalue), so the minimiser is closed form.
The rail, when given, is rigidly bonded as in the base model: the beam has ``m_b + m_r`` and
``EI_b + EI_r`` and the returned EI is the bridge's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.physics.assembly import Beam
from pipeline.physics.fd import Grid, d4_eigenvalues
from pipeline.physics.model import default_dx


@dataclass
class BeamUpdate:
    """Result of :func:`update_beam`."""

    EI_Nm2: float
    EI_std_Nm2: float
    f_theo_Hz: list[float]
    residuals: list[float]
    modes_used: list[int]
    h_m: float
    EI_grid_Nm2: np.ndarray
    objective: np.ndarray


def update_beam(
    f_Hz: Sequence[float],
    *,
    span_m: float,
    mass_kg_m: float,
    modes: Sequence[int] | None = None,
    f_std_Hz: Sequence[float] | None = None,
    track: Beam | None = None,
    dx_m: float | None = None,
    weights: Sequence[float] | None = None,
) -> BeamUpdate:
    """Bending stiffness of the bridge from identified bending frequencies.

    Parameters
    ----------
    f_Hz : sequence of float
        Identified bending frequencies (Hz).
    modes : sequence of int, optional
        Their mode numbers n (default 1, 2, ...).
    f_std_Hz : sequence of float, optional
        Their standard deviations, carried to EI (and, without ``weights``, the weights 1/var
        of the relative eigenvalue residuals).
    weights : sequence of float, optional
        Weights of the residuals; the paper's choice is 1.
    """
    f = np.asarray(f_Hz, float)
    n = np.arange(1, len(f) + 1) if modes is None else np.asarray(modes, int)
    grid = Grid.from_dx(span_m, default_dx(span_m) if dx_m is None else dx_m)
    m = mass_kg_m + (track.mass_kg_m if track else 0.0)
    c = d4_eigenvalues(grid.n_intervals, grid.h, n) / m
    lam = (2 * np.pi * f) ** 2
    rel_std = None if f_std_Hz is None else 2 * np.asarray(f_std_Hz, float) / f
    if weights is not None:
        w = np.asarray(weights, float)
    elif rel_std is not None and np.all(rel_std > 0):
        w = 1 / rel_std**2
    else:
        w = np.ones_like(f)
    a = c / lam
    ei_total = float((w * a).sum() / (w * a**2).sum())
    ei_rail = track.EI_Nm2 if track else 0.0
    # d(EI)/d(lambda~_n), from EI = sum w a / sum w a^2 with a = c / lambda~
    s1, s2 = (w * a).sum(), (w * a**2).sum()
    da = -a / lam
    grad = (w * da * s2 - s1 * 2 * w * a * da) / s2**2
    ei_std = (
        float(np.sqrt(((grad * lam * rel_std) ** 2).sum())) if rel_std is not None else float("nan")
    )
    f_theo = np.sqrt(c * ei_total) / (2 * np.pi)
    grid_ei = ei_total * np.linspace(0.5, 1.5, 201)
    obj = np.array([(w * ((c * e - lam) / lam) ** 2).sum() for e in grid_ei])
    return BeamUpdate(
        ei_total - ei_rail,
        ei_std,
        f_theo.tolist(),
        ((c * ei_total - lam) / lam).tolist(),
        n.tolist(),
        grid.h,
        grid_ei - ei_rail,
        obj,
    )


def beam_mac(shape: np.ndarray, x_m: np.ndarray, n: int, span_m: float) -> float:
    """MAC of a shape at positions ``x_m`` against ``sin(n pi x / L)``."""
    ref = np.sin(n * np.pi * np.asarray(x_m) / span_m)
    s = np.asarray(shape, float)
    return float((s @ ref) ** 2 / ((s @ s) * (ref @ ref)))


MAC_MIN = 0.8
"""Least MAC between an identified bending mode's shape and ``sin(n pi x / L)`` for the mode to
be used as the beam's n-th mode."""


def mismatched_shapes(
    orders: Sequence[int], f_Hz: Sequence[float], macs: Sequence[float], mac_min: float = MAC_MIN
) -> list[str]:
    """Descriptions of the modes whose shape does not look like the beam mode of their order.

    A short ambient record can miss a mode, and the next one is then numbered in its place;
    its frequency would set EI several times off.  Each entry names the mode, its frequency and
    its MAC.
    """
    return [
        f"bending mode {n} ({f:.3f} Hz) has MAC {mac:.3g} with sin({n} pi x / L), below {mac_min}"
        for n, f, mac in zip(orders, f_Hz, macs, strict=True)
        if not mac >= mac_min
    ]
