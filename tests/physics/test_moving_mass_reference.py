"""The time-varying path against an independent modal moving-mass code (issue 13).

``tests/reference/modal.py`` integrates the same physics in the beam's exact sine modes with
RK4 and calls no solver of ``pipeline.physics``.  The case is the synthetic campaign's bridge
(pipeline/synth/campaign.py, rail rigidly bonded as without ``ballast_coupling``), undamped,
with the first two vehicles of its regional train lumped (three loads, 400, 800 and 650 kN at
110 km/h), so that the bridge rings near resonance with the riders on it.
"""

import numpy as np
import pytest

from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.paper import TRACK
from pipeline.physics.trains import Train
from pipeline.synth.campaign import TRAIN_TABLES, SynthSpec
from tests.reference import modal

SPEC = SynthSpec()
MIDSPAN_M = SPEC.span_m / 2
SPEED_M_S = 110 / 3.6
TRAIN = Train(Train.from_manifest("r", TRAIN_TABLES["regional-2L7C"]).vehicles[:2], True, "two")
SPRUNG = {"sprung_fraction": 0.85, "body_freq_Hz": 1.5, "body_zeta": 0.15}
# until 0.2 s after the last load has left, at the record's 1 kHz
T_S = np.arange(-0.02, (TRAIN.lumped().offsets_m.max() + SPEC.span_m) / SPEED_M_S + 0.2, 1e-3)


def ours(effects, dx_m):
    case = BridgeCase(
        SPEC.span_m, SPEC.mass_kg_m, SPEC.EI_Nm2, TRAIN, SPEED_M_S, (MIDSPAN_M,), SPEC.track
    )
    return Model(case, effects, dx_m=dx_m).simulate(T_S, {"base.t_entry_s": 0.0})[0]


def reference(mass_fraction, sprung=None):
    forces = TRAIN.lumped()
    beam = modal.Beam(
        SPEC.span_m, SPEC.mass_kg_m + TRACK.mass_kg_m, SPEC.EI_Nm2 + TRACK.EI_Nm2, 0.0
    )
    riders = modal.Riders(forces.offsets_m, forces.loads_N, mass_fraction, **(sprung or {}))
    # 12 modes, 0.2 ms: within 0.08 um of 20 modes and 0.1 ms (measured on this case)
    return modal.simulate(
        beam, riders, SPEED_M_S, T_S, np.array([MIDSPAN_M]), n_modes=12, dt_s=2e-4
    )[0]


@pytest.fixture(scope="module")
def whole_mass():
    """Errors (m) of our path at h = 0.25 m and 0.125 m, the whole axle mass riding."""
    ref = reference(1.0)
    effects = [("train_mass", {"mass_fraction": 1.0})]
    return [np.abs(ours(effects, dx) - ref).max() for dx in (0.25, 0.125)], np.abs(ref).max()


def test_the_whole_axle_mass_agrees_with_the_modal_reference(whole_mass):
    (err_h, err_h2), peak = whole_mass
    assert peak > 1e-3  # about 1.1 mm
    # Measured: 1.97 um at h = 0.25 m, 0.68 um at 0.125 m, 0.36 um at 0.0625 m (the old path:
    # 4.5, 3.5 and 3.4 um, not converging with h: the static modes' curvature under the loads
    # was missing from the masses' convective acceleration, and Newmark stepped at 1 ms)
    assert err_h2 < 1.0e-6
    assert err_h < 3.0e-6


def test_the_whole_axle_mass_converges_at_second_order(whole_mass):
    (err_h, err_h2), _ = whole_mass
    # what is left is the grid's: second order in h (measured ratio 2.9; the old path's 1.3)
    assert err_h / err_h2 > 2.4


def test_sprung_bodies_agree_with_the_modal_reference():
    ref = reference(0.15, SPRUNG)
    effects = [("train_mass", {"mass_fraction": 0.15}), ("vehicle_suspension", SPRUNG)]
    err = np.abs(ours(effects, 0.125) - ref).max()
    # Measured: 0.34 um at h = 0.125 m (0.80 at 0.25 m); the old path: 1.5 um (1.9)
    assert err < 0.6e-6
