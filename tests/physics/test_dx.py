"""The default grid spacing keeps the discretization error at the laser below a third of the
laser noise (2 micrometres, docs/formats.md / the sample campaign's truth)."""

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.model import Model, default_dx

LASER_NOISE_M = 2e-6


SUPPORTS = {
    "pinned": {},
    "elastic_bearings": {"elastic_bearings.compliance_m_N": 2e-10},
    "rotational_restraint": {"rotational_restraint.k_theta_Nm_rad": 1e9},
}


@pytest.mark.parametrize("support", list(SUPPORTS))
def test_default_dx_error_is_below_a_third_of_the_laser_noise(support):
    case = paper.paper_case()
    t = np.arange(-0.3, 7.0, 1e-3)
    settings = SUPPORTS[support]
    effects = ["bridge_damping", "axle_loads"] + [k.split(".")[0] for k in settings]
    h = default_dx(case.span_m)
    y = {
        f: (m := Model(case, effects, dx_m=h / f)).simulate(t, m.values(settings))[0]
        for f in (1, 2, 4)
    }
    coarse, half = np.abs(y[1] - y[4]).max(), np.abs(y[2] - y[4]).max()
    # second order, which the calibration's Richardson step relies on: (1 - 1/16) / (1/4 - 1/16)
    # = 5 between the two differences to h/4 (the bearings' approach ramp is a physical length,
    # so the supports converge like the span)
    assert coarse / half == pytest.approx(5.0, rel=0.2)
    # the fine grid's own error is 1/16 of the coarse one's
    assert coarse * 16 / 15 < LASER_NOISE_M / 3
    assert 0.2 < h < 0.3
