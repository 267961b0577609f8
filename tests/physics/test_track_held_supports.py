"""Elastic bearings under a track held at the abutments (issue 23, item 3).

An independent FE model (tests/physics/track_fe.py: Hermite deck on a spring per support, the
rail continuous over the deck and 10 m of approach each side, on a Kelvin layer over the deck
and on the embankment beyond) against ``elastic_bearings`` with ``held_track`` (the rail its own beam on the
layer and on the embankment, continuous over the deck's ends) and the hinged form
``elastic_bearings`` (the rail resting on the deck's ends, the approach ramp onto the bearing).
docs/physics.md, "The track held at the abutments", quotes these numbers.
"""

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.assembly import Beam
from pipeline.physics.effects.contract import check_effect
from pipeline.physics.effects.library import HeldTrack
from pipeline.physics.model import FAST, BridgeCase, Model
from pipeline.physics.trains import (
    Train,
    Vehicle,
    decay_per_m,
    junction_end_stiffness,
    junction_share,
)
from tests.physics.track_fe import TrackFE

L = paper.SPAN_M
AXLE_N = 200e3
KF, CF = paper.KF_PA, paper.CF_PAS
HEAVY = Beam(120.0, 12.8e6)
UIC60 = Beam(120.42, 1.2831e7)  # two UIC60 rails, as in tests/track_reference
#: one axle crossing statically from 5 m before the deck to 5 m after it
X_STATIC = np.linspace(-5.0, L + 5.0, 1201)  # every 2.5 cm
BEARINGS = [1e9, 2e9, 5e9, 1e10, 2e10]
UM = 1e-6


def case_for(train: Train, speed: float, track: Beam = paper.TRACK) -> BridgeCase:
    return BridgeCase(L, paper.MASS_KG_M, paper.EI_NM2, train, speed, (L / 2,), track)


ONE_AXLE = Train((Vehicle("axle", 1.0, (0.0,), (AXLE_N,)),), True, "one-axle")
BOGIE = Train((Vehicle("bogie", 3.0, (0.5, 3.0), (AXLE_N, AXLE_N)),), True, "bogie")


@cache
def fe_static(k_bearing: float, ke: float = KF, heavy: bool = False) -> np.ndarray:
    rail = HEAVY if heavy else paper.TRACK
    fe = TrackFE(
        k_bearing_N_m=k_bearing,
        ke_Pa=ke,
        ce_Pas=CF * ke / KF,  # (the static lines do not depend on it)
        rail_mass_kg_m=rail.mass_kg_m,
        rail_EI_Nm2=rail.EI_Nm2,
    )
    return fe.static(X_STATIC, AXLE_N)["w_mid_m"]


def ours_static(effects, heavy: bool = False, dx_m: float | None = None) -> np.ndarray:
    case = case_for(ONE_AXLE, 10.0, HEAVY if heavy else paper.TRACK)
    model = Model(case, ["axle_loads", *effects], dx_m=dx_m)
    return model.simulate_static(X_STATIC / 10.0)[0]


def held(k_bearing: float, ke: float = KF, ce: float | None = None):
    """Elastic bearings under the held track: ``elastic_bearings`` with ``held_track``."""
    ce = CF * ke / KF if ce is None else ce
    return [
        ("elastic_bearings", {"compliance_m_N": 1 / k_bearing}),
        ("held_track", {"embankment_Pa": ke, "embankment_Pas": ce}),
    ]


def hinged(k_bearing: float):
    return ("elastic_bearings", {"compliance_m_N": 1 / k_bearing})


def test_junction_closed_forms():
    # equal foundations: Hetenyi's infinite beam, half of a force at the junction each side
    a = np.linspace(0.0, 3.0, 31)
    beta = decay_per_m(paper.TRACK.EI_Nm2, KF)
    share = junction_share(a, paper.TRACK.EI_Nm2, KF, KF)
    np.testing.assert_allclose(share, 0.5 * np.exp(-beta * a) * np.cos(beta * a), atol=1e-12)
    assert junction_end_stiffness(paper.TRACK.EI_Nm2, KF, KF) == pytest.approx(
        KF / (4 * beta), rel=1e-12
    )
    # the scales docs/physics.md quotes: beta = 2.89 1/m, 1/beta = 0.35 m, beta h = 0.72 on the default grid,
    # a 200 kN axle presses the rail 0.59 mm into the layer and settles 5e9 N/m by 40 um; the
    # layer's relaxation time c/k = 30 ms is 0.9 m of travel at 110 km/h, beta v c/k = 2.6
    h = Model(paper.paper_case(), []).grid.h
    tau = CF / KF
    assert beta == pytest.approx(2.89, abs=0.005)
    assert 1 / beta == pytest.approx(0.35, abs=0.005)
    assert beta * h == pytest.approx(0.72, abs=0.005)
    assert AXLE_N * beta / (2 * KF) == pytest.approx(0.59e-3, abs=0.005e-3)
    assert tau == pytest.approx(0.030, abs=0.0005)
    assert tau * 110 / 3.6 == pytest.approx(0.9, abs=0.01)
    assert beta * tau * 110 / 3.6 == pytest.approx(2.6, abs=0.05)
    # a softer embankment takes less: 0.311 of a force at the deck's end instead of 0.5
    assert junction_share(0.0, paper.TRACK.EI_Nm2, KF, 1e8)[0] == pytest.approx(0.311, abs=1e-3)


def test_the_fe_carries_the_closed_forms():
    # the deck's end barely moves against the rail (40 um against 0.6 mm), so the FE's bearings
    # carry the junction's static shares: a force on the approach sends junction_share onto the
    # deck, and the track's end restraint K_t takes its part of a central force
    x_app = np.array([-0.5, -0.25])
    fe = TrackFE(k_bearing_N_m=5e9)
    r = fe.static(np.concatenate([x_app, [L / 2]]), AXLE_N)
    total = r["R_left_N"] + r["R_right_N"]
    share = junction_share(-x_app, paper.TRACK.EI_Nm2, KF, KF)
    np.testing.assert_allclose(total[:2] / AXLE_N, share, atol=4e-3)
    kt = junction_end_stiffness(paper.TRACK.EI_Nm2, KF, KF)  # 4.24e7 N/m
    assert kt == pytest.approx(4.24e7, rel=1e-3)
    assert r["R_left_N"][2] / (AXLE_N / 2) == pytest.approx(5e9 / (5e9 + kt), abs=2e-4)


@pytest.mark.parametrize("k_bearing", BEARINGS)
def test_static_influence_line_agrees_with_the_fe(k_bearing):
    fe = fe_static(k_bearing)
    new = np.abs(ours_static([*held(k_bearing)]) - fe).max()
    old = np.abs(ours_static([hinged(k_bearing)]) - fe).max()
    fine = np.abs(ours_static([*held(k_bearing)], dx_m=L / 160) - fe).max()
    # measured 1.49, 0.85, 0.46, 0.32, 0.29 um on the default grid (h = 0.248 m), a quarter of
    # that at h / 2; the hinged form 48.8, 22.5, 8.2, 3.9, 2.0 um
    limits = {1e9: 1.6, 2e9: 0.95, 5e9: 0.5, 1e10: 0.36, 2e10: 0.33}
    hinged_at_least = {1e9: 48, 2e9: 22, 5e9: 8, 1e10: 3.8, 2e10: 1.9}
    assert new <= limits[k_bearing] * UM
    assert fine <= new / 3.6  # second order: h / 2 is four times closer
    assert old >= hinged_at_least[k_bearing] * UM


@pytest.mark.parametrize("k_bearing", [1e9, 5e9, 2e10])
def test_static_influence_line_on_a_softer_embankment(k_bearing):
    fe = fe_static(k_bearing, 1e8)
    new = np.abs(ours_static([*held(k_bearing, 1e8)]) - fe).max()
    # taking the deck's modulus for the embankment's instead is a micrometre or more
    wrong = np.abs(ours_static([*held(k_bearing, KF)]) - fe).max()
    # measured 0.86, 0.25, 0.22 um; with the deck's modulus 24.6, 5.1, 1.6 um
    assert new <= {1e9: 0.95, 5e9: 0.28, 2e10: 0.25}[k_bearing] * UM
    assert wrong >= {1e9: 24.0, 5e9: 5.0, 2e10: 1.5}[k_bearing] * UM


@pytest.mark.parametrize("k_bearing", [1e9, 5e9, 2e10])
def test_static_influence_line_with_a_heavy_rail(k_bearing):
    # 120 kg/m, 12.8e6 N m^2: measured 0.56, 0.23, 0.17 um (hinged: 47.9, 4.9, 2.9 um)
    fe = fe_static(k_bearing, heavy=True)
    new = np.abs(ours_static([*held(k_bearing)], heavy=True) - fe).max()
    old = np.abs(ours_static([hinged(k_bearing)], heavy=True) - fe).max()
    assert new <= {1e9: 0.62, 5e9: 0.25, 2e10: 0.19}[k_bearing] * UM
    assert old >= {1e9: 47.0, 5e9: 4.8, 2e10: 2.8}[k_bearing] * UM


def test_pinned_supports_and_the_held_tracks_own_end_effect():
    # elastic bearings at compliance 0 are rigid supports, bit for bit
    base = ours_static([])
    assert np.array_equal(ours_static([("elastic_bearings", {"compliance_m_N": 0.0})]), base)
    # the held track moves the record on rigid supports too: a force near the deck's end
    # is partly carried into the embankment, which moves the centroid of what the deck carries
    # inward (P / 4 beta at the end); the base model does not have it: 3.26 um (3.61 um on the
    # softer embankment) per 200 kN axle
    fe = fe_static(np.inf)
    assert np.abs(base - fe).max() == pytest.approx(3.26 * UM, abs=0.01 * UM)
    soft = fe_static(np.inf, 1e8)
    assert np.abs(base - soft).max() == pytest.approx(3.61 * UM, abs=0.01 * UM)
    # the held track on rigid supports carries it, and very stiff bearings under it tend
    # to the same line (continuous at compliance 0)
    pinned = ours_static([("held_track", {"embankment_Pa": KF, "embankment_Pas": CF})])
    assert np.abs(pinned - fe).max() <= 0.3 * UM
    stiff = ours_static([*held(1e13)])
    assert np.abs(stiff - pinned).max() <= AXLE_N / 1e13  # at most the bearing's own settlement


SPEED = 110 / 3.6
T_DYN = np.arange(-0.05, (L + 3.0 + 3.0) / SPEED, 1e-3)


@cache
def fe_dynamic(k_bearing: float) -> np.ndarray:
    fe = TrackFE(k_bearing_N_m=k_bearing)
    return fe.dynamic(np.array([0.5, 3.0]), np.full(2, AXLE_N), SPEED, T_DYN, 2e-4, -4.0 / SPEED)[
        "w_mid_m"
    ]


@pytest.mark.parametrize("k_bearing", [1e9, 5e9, 2e10])
def test_dynamic_crossing_agrees_with_the_fe(k_bearing):
    # a bogie (2 x 200 kN) at 110 km/h, undamped deck, the Kelvin layer and embankment damped
    fe = fe_dynamic(k_bearing)
    case = case_for(BOGIE, SPEED)
    new = Model(case, ["axle_loads", *held(k_bearing)]).simulate(T_DYN)[0] - fe
    old = Model(case, ["axle_loads", hinged(k_bearing)]).simulate(T_DYN)[0] - fe
    # measured max / rms 1.46 / 0.47, 1.07 / 0.36, 0.88 / 0.24 um (peak 714 to 512 um); the
    # hinged form 88.5 / 24.8, 13.6 / 7.3, 5.2 / 2.4 um
    limits = {1e9: (1.6, 0.52), 5e9: (1.2, 0.4), 2e10: (0.97, 0.27)}
    assert np.abs(new).max() <= limits[k_bearing][0] * UM
    assert np.sqrt(np.mean(new**2)) <= limits[k_bearing][1] * UM
    assert np.abs(old).max() >= {1e9: 85.0, 5e9: 13.0, 2e10: 5.0}[k_bearing] * UM


def test_the_held_effect_keeps_the_contract():
    assert check_effect(HeldTrack, paper.paper_case()) == []


def test_the_held_system_and_the_layer():
    # default grid: 81 deck degrees of freedom (the supports free), 105 of the rail (13 cells of
    # approach rail each side, pinned at their far ends)
    model = Model(paper.paper_case(), [*held(5e9)])
    system = model.system()
    assert system.n_dofs == 186
    assert system.notes["held_approach_m"] == pytest.approx(13 * model.grid.h)
    assert len(system.load_x_m) == 80 + 2 * 13 + 1
    assert system.is_symmetric()
    # with a rigid layer the held rail lies on the paper's layer, ballast_coupling's default
    t = np.arange(-0.3, 2.0, 1e-3)
    rigid = model.simulate(t)
    layered = Model(paper.paper_case(), [*held(5e9), "ballast_coupling"]).simulate(t)
    np.testing.assert_array_equal(rigid, layered)


@cache
def fe_dynamic_track_set(k_bearing: float) -> np.ndarray:
    # tests/track_reference's track: two UIC60 rails on an embankment of 1e8 Pa, 2e5 Pa s
    fe = TrackFE(
        k_bearing_N_m=k_bearing,
        ke_Pa=1e8,
        ce_Pas=2e5,
        rail_mass_kg_m=UIC60.mass_kg_m,
        rail_EI_Nm2=UIC60.EI_Nm2,
    )
    return fe.dynamic(np.array([0.5, 3.0]), np.full(2, AXLE_N), SPEED, T_DYN, 2e-4, -4.0 / SPEED)[
        "w_mid_m"
    ]


@pytest.mark.parametrize("k_bearing", [2e9, 5e9])
def test_dynamic_crossing_on_a_lightly_damped_embankment(k_bearing):
    # the embankment's damping matters dynamically: it damps the bearings' mode through the
    # track; given (2e5 Pa s) it agrees, taken with the deck layer's c / k (2.96e6) it does not
    fe = fe_dynamic_track_set(k_bearing)
    case = case_for(BOGIE, SPEED, UIC60)
    right = Model(case, ["axle_loads", *held(k_bearing, 1e8, 2e5)]).simulate(T_DYN)[0] - fe
    wrong = Model(case, ["axle_loads", *held(k_bearing, 1e8)]).simulate(T_DYN)[0] - fe
    old = Model(case, ["axle_loads", hinged(k_bearing)]).simulate(T_DYN)[0] - fe
    # measured max / rms 0.58 / 0.23 and 0.43 / 0.17 um; the wrong damping 19.2 and 8.5 um max,
    # the hinged form 30.6 and 10.5 um
    assert np.abs(right).max() <= {2e9: 0.65, 5e9: 0.5}[k_bearing] * UM
    assert np.sqrt(np.mean(right**2)) <= {2e9: 0.26, 5e9: 0.19}[k_bearing] * UM
    assert np.abs(wrong).max() >= {2e9: 18.5, 5e9: 8.0}[k_bearing] * UM
    assert np.abs(old).max() >= {2e9: 30.0, 5e9: 10.0}[k_bearing] * UM


def test_the_truncated_solver_with_the_held_track():
    # searches run FAST (modes to 200 Hz integrated, the rest static): 0.14 um off the full
    # solver at the laser, paper's train, 2 % damping, 5e9 N/m
    t = np.arange(-0.3, 7.0, 1e-3)
    model = Model(paper.paper_case(), ["axle_loads", "bridge_damping", *held(5e9)])
    full = model.simulate(t)[0]
    fast = model.with_truncation(FAST).simulate(t)[0]
    assert np.abs(full - fast).max() <= 0.16 * UM


def test_the_held_track_on_the_track_reference_record():
    # tests/track_reference's nothing-hidden record (pinned deck, continuous rail, real axles;
    # another code): at the true values the base model with the real axles is far from the
    # FE's noise-free record, the held track on its embankment is within the laser noise
    import json

    from pipeline.ingest.campaign import read_campaign
    from pipeline.signal.passage import campaign_record

    folder = Path(__file__).resolve().parents[1] / "track_reference" / "data" / "none_s00"
    truth = json.loads((folder / "truth.json").read_text())
    campaign = read_campaign(folder / "campaign")
    rec = campaign_record(campaign, "P1")
    w_true = np.load(folder / "w_true.npy").astype(float)
    p = truth["params"]
    case = BridgeCase.for_passage(campaign.manifest, "P1", p["base.EI_Nm2"], (rec.x_m,))
    at = {"base.t_entry_s": p["base.t_entry_s"], "base.offset_m": 0.0}
    phys = truth["physics"]
    track = {"embankment_Pa": phys["embankment_ke_Pa"], "embankment_Pas": phys["embankment_ce_Pas"]}

    def rms(effects) -> float:
        w = Model(case, effects).simulate(rec.t_s, at)[0]
        return float(np.sqrt(np.mean((w - w_true) ** 2)))

    assert rms(["axle_loads"]) == pytest.approx(13.9 * UM, abs=0.3 * UM)
    assert rms(["axle_loads", ("held_track", track)]) <= 1.9 * UM
