"""Standard deviations of the beam on elastic bearings that the supports finding fits
(:mod:`pipeline.updating.supports`), from the identified frequencies' standard deviations.

The finding fits the nondimensional bearing stiffness ``K = k L^3 / EI`` to ``f2 / f1`` and EI
to f1 (:func:`pipeline.updating.supports._ratio_fit`, ``_fit``); it gives no uncertainty. Here
the same fit is repeated at ``f1 +- sigma1`` and ``f2 +- sigma2`` (central differences, the two
frequencies independent) and the linearised standard deviations of EI and of the compliance
``1 / k`` follow. For pinned supports the compliance is 0 and its standard deviation is the
compliance whose ``f2 / f1`` lies one standard deviation of the ratio below the pinned beam's:
the softest bearings the modes cannot tell from pinned supports at one sigma.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.physics.assembly import Beam
from pipeline.physics.fd import Grid
from pipeline.physics.model import default_dx
from pipeline.updating.supports import _family_ratio, _fit, _ratio_fit


@dataclass(frozen=True)
class BearingEstimate:
    """A beam on elastic bearings fitted to f1 and ``f2 / f1``, with standard deviations.

    Attributes
    ----------
    EI_Nm2, EI_std_Nm2 : float
        The bridge's EI (without the rails') and its standard deviation (N m^2).
    compliance_m_N, compliance_std_m_N : float
        Vertical compliance per support ``1 / k`` and its standard deviation (m/N).
    """

    EI_Nm2: float
    EI_std_Nm2: float
    compliance_m_N: float
    compliance_std_m_N: float


def _grid(span_m: float, dx_m: float | None) -> Grid:
    return Grid.from_dx(span_m, default_dx(span_m) if dx_m is None else dx_m)


def _bearing_fit(f1: float, f2: float, grid: Grid, m: float, ei_rail: float):
    """(EI, compliance) of the beam on bearings with these f1, f2 (None: ratio out of range)."""
    t = _ratio_fit(grid, "elastic_bearings", f2 / f1)
    if t is None:
        return None
    fit = _fit("elastic_bearings", "f2/f1", t, f1, m, ei_rail, grid)
    return np.array([fit.EI_Nm2, fit.value])


def bearing_estimate(
    f1_Hz: float,
    f2_Hz: float,
    f1_std_Hz: float,
    f2_std_Hz: float,
    *,
    span_m: float,
    mass_kg_m: float,
    track: Beam | None = None,
    dx_m: float | None = None,
) -> BearingEstimate | None:
    """The supports finding's beam on elastic bearings (from f1 and ``f2 / f1``) with the
    standard deviations of EI and the compliance, propagated from those of f1 and f2.

    Parameters
    ----------
    f1_Hz, f2_Hz : float
        Identified frequencies of bending modes 1 and 2 (Hz).
    f1_std_Hz, f2_std_Hz : float
        Their standard deviations (Hz).
    span_m : float
        Span L (m).
    mass_kg_m : float
        The bridge's mass per length (kg/m); the rails', when given, are added.
    track : Beam, optional
        Rails bonded rigidly, as in the base model.
    dx_m : float, optional
        Grid spacing (m); default that of the simulator.

    Returns
    -------
    BearingEstimate or None
        None when ``f2 / f1`` is outside the family of beams on elastic bearings.
    """
    grid = _grid(span_m, dx_m)
    m = mass_kg_m + (track.mass_kg_m if track else 0.0)
    ei_rail = track.EI_Nm2 if track else 0.0
    mid = _bearing_fit(f1_Hz, f2_Hz, grid, m, ei_rail)
    if mid is None:
        return None
    var = np.zeros(2)
    for df1, df2 in ((f1_std_Hz, 0.0), (0.0, f2_std_Hz)):
        hi = _bearing_fit(f1_Hz + df1, f2_Hz + df2, grid, m, ei_rail)
        lo = _bearing_fit(f1_Hz - df1, f2_Hz - df2, grid, m, ei_rail)
        if hi is None or lo is None:  # one side out of the family: one-sided difference
            side = hi if hi is not None else lo
            var += (side - mid) ** 2 if side is not None else np.inf
        else:
            var += ((hi - lo) / 2) ** 2
    std = np.sqrt(var)
    return BearingEstimate(float(mid[0]), float(std[0]), float(mid[1]), float(std[1]))


def pinned_compliance_std(
    f1_Hz: float,
    f2_Hz: float,
    f1_std_Hz: float,
    f2_std_Hz: float,
    *,
    span_m: float,
    mass_kg_m: float,
    track: Beam | None = None,
    dx_m: float | None = None,
) -> float:
    """The compliance (m/N per support) of the bearings whose ``f2 / f1`` lies one standard
    deviation of the measured ratio below the pinned beam's: the standard deviation of the
    compliance 0 that pinned supports are given.

    Parameters
    ----------
    f1_Hz, f2_Hz, f1_std_Hz, f2_std_Hz : float
        Identified frequencies of bending modes 1 and 2 and their standard deviations (Hz).
    span_m, mass_kg_m, track, dx_m
        As for :func:`bearing_estimate`.

    Returns
    -------
    float
        Compliance (m/N); inf when the ratio's standard deviation spans the whole family.
    """
    grid = _grid(span_m, dx_m)
    m = mass_kg_m + (track.mass_kg_m if track else 0.0)
    ei_rail = track.EI_Nm2 if track else 0.0
    ratio = f2_Hz / f1_Hz
    ratio_std = ratio * float(np.hypot(f1_std_Hz / f1_Hz, f2_std_Hz / f2_Hz))
    pinned = _family_ratio(grid, "elastic_bearings", 8.0)
    t = _ratio_fit(grid, "elastic_bearings", pinned - ratio_std)
    if t is None:
        return float("inf")
    return float(_fit("elastic_bearings", "f2/f1", t, f1_Hz, m, ei_rail, grid).value)
