"""What ballast_coupling does with the paper's Table 3 values (the physics, not the claim).

ARCHITECTURE.md section 8: with a 20 kg/m rail the layer cannot damp the bridge's first mode,
and k_f, c_f barely move the midspan response (REFERENCES.md: at most 7.5e-4 of the peak over
the paper's whole ranges).
"""

import numpy as np
import pytest

from pipeline.physics import paper
from pipeline.physics.closed_forms import two_beam_roots
from pipeline.physics.fd import d4_eigenvalues
from pipeline.physics.model import Model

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
    assert zeta1 < 1e-7  # REFERENCES.md: about 2e-8, not the paper's ~100 %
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
