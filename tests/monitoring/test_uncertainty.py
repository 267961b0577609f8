"""The standard deviations of the supports finding's beam on elastic bearings."""

from __future__ import annotations

import numpy as np

from pipeline.physics.assembly import Beam
from pipeline.updating.supports import assess_supports
from pipeline.updating.uncertainty import bearing_estimate, pinned_compliance_std

KW = dict(span_m=19.85, mass_kg_m=28015.0, track=Beam(120.42, 1.2831e7))
F = (8.3206, 30.094, 0.0058, 0.0122)  # bearings_1e10's identified f1, f2 and sigmas (Hz)


def test_the_estimate_is_the_supports_findings_fit():
    x = np.linspace(0, 19.85, 7)
    shapes = [np.sin(np.pi * x / 19.85) + 0.05, np.sin(2 * np.pi * x / 19.85)]
    a = assess_supports([1, 2], F[:2], shapes, [x, x], f_std_Hz=F[2:], **KW)
    fit = next(f for f in a.fits if f.source == "f2/f1")
    est = bearing_estimate(*F, **KW)
    assert np.isclose(est.EI_Nm2, fit.EI_Nm2) and np.isclose(est.compliance_m_N, fit.value)


def test_the_standard_deviations_scale_with_the_frequencies():
    one = bearing_estimate(*F, **KW)
    two = bearing_estimate(*F[:2], 2 * F[2], 2 * F[3], **KW)
    # linear propagation: twice the frequencies' sigmas, twice the parameters' (to the
    # curvature of the family over +-2 sigma)
    assert np.isclose(two.EI_std_Nm2, 2 * one.EI_std_Nm2, rtol=0.05)
    assert np.isclose(two.compliance_std_m_N, 2 * one.compliance_std_m_N, rtol=0.05)
    assert 0 < one.compliance_std_m_N < 0.05 * one.compliance_m_N


def test_pinned_supports_get_the_softest_bearings_one_sigma_hides():
    s = pinned_compliance_std(8.596, 34.37, 0.0067, 0.034, **KW)
    s2 = pinned_compliance_std(8.596, 34.37, 0.0134, 0.068, **KW)
    assert 0 < s < 1e-11 and 1.5 * s < s2 < 2.5 * s
