"""What ballast_coupling does with the paper's Table 3 values (the physics, not the claim).

The paper's errata (docs/physics.md): with a 20 kg/m rail the layer cannot damp the bridge's first mode,
and k_f, c_f barely move the midspan response (the closed form: at most 7.5e-4 of the peak over
the paper's whole ranges).  With elastic bearings the rail rests on the deck's ends (it settles
with them) and the layer stays as neutral; the independent FE of tests/reference agrees.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.ingest.campaign import read_campaign
from pipeline.physics import paper
from pipeline.physics.closed_forms import two_beam_roots
from pipeline.physics.fd import d4_eigenvalues
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import APPROACH_M, Train, Vehicle
from pipeline.signal.passage import campaign_record

REFERENCE = Path(__file__).resolve().parents[1] / "reference" / "data"

T = np.arange(-0.2, 7.0, 1e-3)


def test_first_mode_damping_matches_the_quartic_and_is_negligible():
    model = Model(paper.paper_case(), ["ballast_coupling"], dx_m=paper.DX_M)
    modal = model.solver().modal
    n_int = model.grid.n_intervals
    roots = two_beam_roots(
        d4_eigenvalues(n_int, model.grid.h, 1),
        paper.TRACK.mass_kg_m,
        paper.TRACK.EI_Nm2,
        paper.MASS_KG_M,
        paper.EI_NM2,
        paper.KF_PA,
        paper.CF_PAS,
    )
    pair = roots[roots.imag > 0][0]
    i = np.argmin(np.abs(modal.lam - pair))
    assert abs(modal.lam[i] - pair) <= 1e-9 * abs(pair)
    zeta1 = modal.damping_ratios()[i]
    assert zeta1 == pytest.approx(-pair.real / abs(pair), rel=1e-3)
    assert zeta1 < 1e-7  # the closed form: about 2e-8, not the paper's ~100 %
    # the other roots: k_f / c_f and the stiff layer mode c_f (1/m_r + 1/m_b)
    real = np.sort(roots[roots.imag == 0].real)
    assert real[1] == pytest.approx(-33.8, rel=1e-2)
    assert real[0] == pytest.approx(-paper.CF_PAS * (1 / 20.0 + 1 / paper.MASS_KG_M), rel=1e-2)


@pytest.mark.parametrize("kf", [6e6, paper.KF_PA, 600e6])
@pytest.mark.parametrize("cf", [1e5, paper.CF_PAS, 100e6])
def test_layer_barely_moves_the_midspan_record(kf, cf):
    case = paper.paper_case()
    rigid = Model(case, dx_m=paper.DX_M).simulate(T)[0]
    ttbi = Model(case, [("ballast_coupling", {"kf_Pa": kf, "cf_Pas": cf})], dx_m=paper.DX_M)
    w = ttbi.simulate(T)[0]
    peak = np.abs(rigid).max()
    assert np.abs(w - rigid).max() <= 7.5e-4 * peak
    assert abs(np.abs(w).max() / peak - 1) <= 2e-4


COMPLIANCE_M_N = 2e-10


def _support_reactions_N(x_m: np.ndarray, load_N: float, span_m: float) -> np.ndarray:
    """Static reactions (N, up) of the left and right support under a force at ``x_m``: lever
    rule on the span, the approach rail's linear share over APPROACH_M beyond each end."""
    left = np.where(x_m < 0, 1 + x_m / APPROACH_M, (span_m - x_m) / span_m)
    right = np.where(x_m > span_m, 1 - (x_m - span_m) / APPROACH_M, x_m / span_m)
    on = (x_m > -APPROACH_M) & (x_m < span_m + APPROACH_M)
    return load_N * np.stack(
        [np.where(on & (x_m <= span_m), left, 0.0), np.where(on & (x_m >= 0), right, 0.0)]
    )


@pytest.mark.parametrize("kf", [6e6, paper.KF_PA])
def test_deck_ends_settle_by_the_compliance_times_the_reaction_with_the_layer(kf):
    # One static force crossing from one approach to the other: whatever the layer, the
    # bearings carry the whole load, so each deck end settles by compliance x reaction (the
    # rail rests on the deck's ends; a rail pinned to the ground there would carry part).
    load_N, speed = 100e3, 10.0
    train = Train((Vehicle("axle", 1.0, (0.0,), (load_N,)),), True, "one-axle")
    span = paper.SPAN_M
    case = BridgeCase(span, paper.MASS_KG_M, paper.EI_NM2, train, speed, (0.0, span), paper.TRACK)
    effects = [
        "axle_loads",  # the axle itself, not the junction rule's two halves
        ("elastic_bearings", {"compliance_m_N": COMPLIANCE_M_N}),
        ("ballast_coupling", {"kf_Pa": kf, "cf_Pas": paper.CF_PAS}),
    ]
    model = Model(case, effects, dx_m=paper.DX_M)
    x = np.linspace(-1.0, span + 1.0, 229)
    w = model.simulate_static(x / speed)
    expected = -COMPLIANCE_M_N * _support_reactions_N(x, load_N, span)
    assert np.abs(w - expected).max() <= 1e-9 * COMPLIANCE_M_N * load_N


def test_layer_with_bearings_barely_moves_the_midspan_record():
    # as on rigid supports: the paper's layer moves the record by 1.1e-5 of its peak
    case = paper.paper_case()
    bearings = [("elastic_bearings", {"compliance_m_N": COMPLIANCE_M_N})]
    rigid = Model(case, bearings, dx_m=paper.DX_M).simulate(T)[0]
    w = Model(case, [*bearings, "ballast_coupling"], dx_m=paper.DX_M).simulate(T)[0]
    assert np.abs(w - rigid).max() <= 5e-5 * np.abs(rigid).max()


def test_layer_with_bearings_agrees_with_the_independent_fe():
    # tests/reference's bearings_5e9 (5e9 N/m per bearing, undamped, lumped train): on our
    # default grid the rigid-layer model is 3.48 um max (1.04 um rms) off the FE's noise-free
    # record, its own discretization; the layer adds 0.02 um to it (it added 150 um when the
    # rail's ends were held at zero while the deck's settled)
    folder = REFERENCE / "bearings_5e9"
    truth = json.loads((folder / "truth.json").read_text())["params"]
    campaign = read_campaign(folder / "campaign")
    record = campaign_record(campaign, "P1")
    w_fe = np.load(folder / "w_true.npy").astype(float)
    case = BridgeCase.for_passage(campaign.manifest, "P1", truth["base.EI_Nm2"], (record.x_m,))
    at = {"base.t_entry_s": truth["base.t_entry_s"]}
    bearings = [("elastic_bearings", {"compliance_m_N": truth["elastic_bearings.compliance_m_N"]})]
    layer = (
        "ballast_coupling",
        {"kf_Pa": truth["ballast_coupling.kf_Pa"], "cf_Pas": truth["ballast_coupling.cf_Pas"]},
    )
    rigid = Model(case, bearings).simulate(record.t_s, at)[0]
    w = Model(case, [*bearings, layer]).simulate(record.t_s, at)[0]
    assert np.abs(w - rigid).max() <= 0.1e-6
    assert np.abs(w - w_fe).max() <= 4e-6
    assert np.sqrt(np.mean((w - w_fe) ** 2)) <= 1.2e-6
