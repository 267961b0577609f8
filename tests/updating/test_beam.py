"""Beam updating (the paper's Eqs. 16-18) on the simulator's grid."""

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import paper_train
from pipeline.updating.beam import beam_mac, mismatched_shapes, update_beam

#: eigh's round-off on the first eigenvalue: eps times (2N / pi)^4 = 6.6e6 at N = 80
EIGH_RTOL = 100 * np.finfo(float).eps * (2 * 80 / np.pi) ** 4


def test_paper_first_frequency_gives_1_307e11():
    u = update_beam([8.61], span_m=19.85, mass_kg_m=28015.0, f_std_Hz=[0.01])
    # continuous beam: m (2 L^2 f / pi)^2 = 1.3069e11; the FD grid's f is (sin t / t)^2 lower
    assert u.EI_Nm2 == pytest.approx(1.307e11, rel=5e-4)
    assert u.EI_std_Nm2 == pytest.approx(u.EI_Nm2 * 2 * 0.01 / 8.61, rel=1e-9)
    model = Model(BridgeCase(19.85, 28015.0, u.EI_Nm2, paper_train(), 30.0, (9.925,)))
    assert natural_frequencies(model.system(), 1)[0] == pytest.approx(8.61, rel=EIGH_RTOL)
    assert u.f_theo_Hz[0] == pytest.approx(8.61, rel=1e-12)
    i = int(np.argmin(u.objective))
    assert u.EI_grid_Nm2[i] == pytest.approx(u.EI_Nm2, rel=0.006)


def test_with_the_rail_the_updated_base_model_matches_f1():
    u = update_beam(
        [8.61, 34.4], span_m=19.85, mass_kg_m=28015.0, track=paper.TRACK, weights=[1, 0]
    )
    case = BridgeCase(19.85, 28015.0, u.EI_Nm2, paper_train(), 30.0, (9.925,), paper.TRACK)
    assert natural_frequencies(Model(case).system(), 1)[0] == pytest.approx(8.61, rel=EIGH_RTOL)


def test_beam_mac():
    x = np.linspace(0, 19.85, 7)
    assert beam_mac(np.sin(np.pi * x / 19.85), x, 1, 19.85) == pytest.approx(1.0)
    assert beam_mac(np.sin(np.pi * x / 19.85), x, 2, 19.85) == pytest.approx(0.0, abs=1e-12)


def test_a_mode_numbered_in_place_of_a_missed_one_is_named():
    x = np.array([2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5])
    span = 20.0
    first, second = np.sin(np.pi * x / span), np.sin(2 * np.pi * x / span)
    macs = [beam_mac(first, x, 1, span), beam_mac(second, x, 1, span)]
    # the second bending mode's shape is orthogonal to the first's on symmetric sensors
    assert macs[0] == pytest.approx(1.0, abs=1e-12) and macs[1] < 1e-12
    bad = mismatched_shapes([1, 1], [4.0, 16.0], macs)
    assert len(bad) == 1 and "16.000 Hz" in bad[0] and "bending mode 1" in bad[0]
