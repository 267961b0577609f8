"""The time-varying path (train_mass, vehicle_suspension) against closed forms, a fine-step
reference and the LTI path."""

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.effects import EffectError
from pipeline.physics.model import Model
from pipeline.physics.moving_mass import GRAVITY_M_S2, Riders, simulate_time_varying
from pipeline.physics.trains import Forces

NOISE_M = 2e-6


def setup(effects=("bridge_damping",)):
    m = Model(paper.paper_case(), list(effects))
    v = m.values({"base.t_entry_s": 0.0})
    return m, v, m.load_case(v)


def run(m, v, lc, riders, dt, t_end=4.0):
    t = np.arange(0.0, t_end, dt)
    # Newmark at the step given (the path divides a record's step to MAX_STEP_S by default)
    return t, simulate_time_varying(
        m.system(v),
        lc.forces,
        lc.speed_m_s,
        t,
        riders,
        np.array([paper.MIDSPAN_M]),
        max_step_s=dt,
    )[0]


def test_neutral_riders_reproduce_the_lti_path():
    m, v, lc = setup()
    t, y = run(m, v, lc, Riders(), 1e-3)
    ref = m.simulate(t, v)[0]
    # Newmark's period error (w dt)^2 / 12 = 2.4e-4 at mode 1 over 4 s: a tenth of the noise
    assert np.abs(y - ref).max() < NOISE_M / 5


def test_newmark_converges_at_second_order_to_a_fine_step_reference():
    m, v, lc = setup()
    riders = Riders(mass_fraction=0.6, sprung_fraction=0.5, body_freq_Hz=2.0, body_zeta=0.2)
    t_ref, ref = run(m, v, lc, riders, 1.25e-4)
    errs = []
    for dt in (2e-3, 1e-3):
        t, y = run(m, v, lc, riders, dt)
        errs.append(np.abs(y - np.interp(t, t_ref, ref)).max())
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.35)
    assert errs[1] < NOISE_M / 4  # the record's 1 ms step is accurate enough


def test_a_crawling_mass_deflects_the_bridge_as_its_weight_does():
    m, v, _ = setup()  # 2 % damping: the start's small transient dies out
    one = Forces(np.array([0.0]), np.array([60e3 * GRAVITY_M_S2]))
    t = np.arange(0.0, paper.MIDSPAN_M / 0.2, 1e-3)  # 0.2 m/s: quasi-static, inertia vanishes
    sys, x = m.system(v), np.array([paper.MIDSPAN_M])
    y = simulate_time_varying(sys, one, 0.2, t, Riders(mass_fraction=1.0), x)[0]
    y_static = simulate_time_varying(sys, one, 0.2, t, Riders(), x)[0]
    # the inertia force m v^2 w'' is 1e-4 of the weight at 0.2 m/s
    assert np.abs(y - y_static).max() < 1e-3 * np.abs(y_static).max()
    # and the weight alone: 60 t at midspan of the pinned beam, P L^3 / (48 EI)
    w_mid = one.loads_N[0] * paper.SPAN_M**3 / (48 * paper.EI_NM2)
    assert -y_static[-1] == pytest.approx(w_mid, rel=2e-3)


def test_a_stiff_undamped_suspension_is_a_moving_mass():
    m, v, lc = setup()
    _, stiff = run(m, v, lc, Riders(sprung_fraction=1.0, body_freq_Hz=300.0, body_zeta=0.0), 1e-3)
    _, mass = run(m, v, lc, Riders(mass_fraction=1.0), 1e-3)
    _, lti = run(m, v, lc, Riders(), 1e-3)
    change = np.abs(mass - lti).max()
    assert change > 10 * NOISE_M  # the train's inertia is visible at the laser
    assert np.abs(stiff - mass).max() < 0.01 * change


def test_time_varying_effects_through_the_model_and_their_limits():
    m = Model(paper.paper_case(), ["bridge_damping", "train_mass"])
    t = np.arange(0, 3, 1e-3)
    y = m.simulate(t, {"base.t_entry_s": 0.2, "train_mass.mass_fraction": 0.3})[0]
    y0 = m.simulate(t, {"base.t_entry_s": 0.2, "train_mass.mass_fraction": 0.0})[0]
    assert np.abs(y - y0).max() > NOISE_M
    # declared conflicts: refused when the model is built, in either order (the time-stepping
    # path loads points on a structure that decouples in the sine basis)
    for effects in (
        ["load_dispersion", "vehicle_suspension"],
        ["train_mass", "load_dispersion"],
        ["elastic_bearings", "train_mass"],
        ["vehicle_suspension", "rotational_restraint"],
    ):
        with pytest.raises(EffectError, match="cannot be combined with"):
            Model(paper.paper_case(), effects)
