"""A temperature trend shared by every campaign, with steps where the structure changed.

Model of one parameter p over the campaigns i (in time order) that give the deck's temperature
T_i: ``p_i = a_s(i) + g (T_i - T_mean) + e_i``, ``e_i ~ N(0, sigma_i^2)``, with one level
``a_s`` per segment between change points and one slope g (weighted least squares). The change
points are the fewest for which the fit passes the chi-square test at the false-alarm level
(``chi2 <= chi2.ppf(1 - alpha, n - segments - 1)``), the smallest chi-square among as many; g
is then estimated from the temperature differences within segments only, so a step does not
pass for a trend. Without a segment holding two campaigns at different temperatures, or with
no degree of freedom left to test the fit, the trend is not identified.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import scipy.stats

MIN_CAMPAIGNS = 3
"""Campaigns with a temperature needed before a trend is fitted (a level, a slope and one
degree of freedom to test them)."""
MAX_CHANGE_POINTS = 4
"""Most change points searched (every combination of the gaps between campaigns)."""


@dataclass(frozen=True)
class Trend:
    """A fitted temperature trend of one parameter.

    Attributes
    ----------
    identified : bool
        Whether the slope could be estimated and the fit tested.
    slope : float
        g, the parameter's unit per kelvin (0 when not identified).
    slope_std : float
        Its standard deviation.
    slope_rel_per_K : float
        g over the mean of the parameter (1/K).
    gain : numpy.ndarray
        h with ``g = h @ p``, over the campaigns given (zeros when not identified): how each
        campaign's value enters the slope, for the variance of a corrected difference.
    change_points : tuple of int
        Indices i (into the campaigns given) where a segment starts.
    chi2, dof : float, int
        The accepted fit's chi-square and degrees of freedom.
    note : str
        What the data allow, in words.
    """

    identified: bool
    slope: float
    slope_std: float
    slope_rel_per_K: float
    gain: np.ndarray
    change_points: tuple[int, ...]
    chi2: float
    dof: int
    note: str


def _design(t: np.ndarray, cuts: Sequence[int]) -> np.ndarray:
    seg = np.searchsorted(np.asarray(cuts, int), np.arange(len(t)), side="right")
    X = np.zeros((len(t), len(cuts) + 2))
    X[np.arange(len(t)), seg] = 1.0
    X[:, -1] = t - t.mean()
    return X


def _wls(X: np.ndarray, p: np.ndarray, w: np.ndarray):
    """Coefficients, their covariance, the gain matrix and chi-square (None: rank-deficient)."""
    A = X.T @ (w[:, None] * X)
    if np.linalg.matrix_rank(A) < X.shape[1]:
        return None
    cov = np.linalg.inv(A)
    gain = cov @ (X.T * w)
    theta = gain @ p
    chi2 = float(w @ (p - X @ theta) ** 2)
    return theta, cov, gain, chi2


def _candidates(n: int):
    """Change-point sets by size: every combination of the gaps 1..n-1."""
    for k in range(min(MAX_CHANGE_POINTS, n - 3) + 1):
        yield k, list(combinations(range(1, n), k))


def fit_trend(
    temperature_C: Sequence[float], values: Sequence[float], stds: Sequence[float], alpha: float
) -> Trend:
    """The temperature trend of one parameter with steps (module docstring).

    Parameters
    ----------
    temperature_C : sequence of float
        The deck's temperature of each campaign, in time order (degrees C).
    values, stds : sequence of float
        The parameter and its standard deviation per campaign (SI units).
    alpha : float
        False-alarm level of the chi-square test that accepts a set of change points.

    Returns
    -------
    Trend
        Not identified (slope 0) when fewer than :data:`MIN_CAMPAIGNS` campaigns are given or
        no set of change points leaves a testable slope that passes.
    """
    t, p, s = (np.asarray(x, float) for x in (temperature_C, values, stds))
    n = len(t)
    none = np.zeros(n)
    if n < MIN_CAMPAIGNS:
        note = f"{n} campaign(s) give the deck's temperature, {MIN_CAMPAIGNS} are needed"
        return Trend(False, 0.0, float("nan"), 0.0, none, (), float("nan"), 0, note)
    w = 1.0 / s**2
    for k, sets in _candidates(n):
        fits = [(cuts, _wls(_design(t, cuts), p, w)) for cuts in sets]
        ok = [
            (cuts, f)
            for cuts, f in fits
            if f is not None and f[3] <= scipy.stats.chi2.ppf(1 - alpha, n - k - 2)
        ]
        if ok:
            cuts, (theta, cov, gain, chi2) = min(ok, key=lambda cf: cf[1][3])
            g, g_std = float(theta[-1]), float(np.sqrt(cov[-1, -1]))
            note = (
                f"slope fitted over {n} campaigns with {k} step(s) "
                f"(chi2 {chi2:.2f} on {n - k - 2} dof)"
            )
            rel = g / float(np.mean(p))
            return Trend(True, g, g_std, rel, gain[-1], tuple(cuts), chi2, n - k - 2, note)
    note = "no trend with few enough steps fits the campaigns' values within their uncertainty"
    return Trend(False, 0.0, float("nan"), 0.0, none, (), float("nan"), 0, note)
