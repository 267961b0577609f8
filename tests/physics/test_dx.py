"""The default grid spacing keeps the discretization error at the laser below a third of the
laser noise (2 micrometres, FORMATS.md / the sample campaign's truth)."""

import numpy as np

from pipeline.physics import paper
from pipeline.physics.model import Model, default_dx

LASER_NOISE_M = 2e-6


def test_default_dx_error_is_below_a_third_of_the_laser_noise():
    case = paper.paper_case()
    t = np.arange(-0.3, 7.0, 1e-3)
    effects = ["bridge_damping", "axle_loads"]
    h = default_dx(case.span_m)
    coarse = Model(case, effects, dx_m=h).simulate(t)[0]
    fine = Model(case, effects, dx_m=h / 4).simulate(t)[0]
    # second order: the fine grid's own error is 1/16 of the coarse one's
    error = np.abs(coarse - fine).max() * 16 / 15
    assert error < LASER_NOISE_M / 3
    assert 0.2 < h < 0.3
