"""The seed paper's case: the Orte-Falconara span with the Table 3 track and train.

Aloisio, Rosso and Alaggio, "Experimental and analytical investigation of the effect of
ballasted track on the dynamic response of railway bridges under moving loads".  Values as
corrected in docs/physics.md: EI = 1.3068e11 N m^2 (f1 = 8.61 Hz with m = 28015 kg/m;
the paper's printed units are garbled), rail EI = 210 GPa x 833 cm^4.
"""

from __future__ import annotations

from pipeline.physics.assembly import Beam
from pipeline.physics.model import BridgeCase
from pipeline.physics.trains import paper_train

SPAN_M = 19.85
#: rho_c A_c + rho_b A_b = 2500 x 6.67 + 2000 x 5.67 (kg/m).
MASS_KG_M = 28015.0
EI_NM2 = 1.3068e11
#: Rails: rho_s A_r = 2000 x 0.01 kg/m; E_s I_r = 210e9 x 833e-8 N m^2.
TRACK = Beam(20.0, 210e9 * 833e-8)
SPEED_M_S = 110.0 / 3.6
#: The paper's optimum, Eq. 26.
KF_PA = 490.49e6
CF_PAS = 14.50e6
#: The paper's discretization step (Table 3); 19.85 m gives 40 intervals of 0.49625 m.
DX_M = 0.5
MIDSPAN_M = SPAN_M / 2


def paper_case(x_out_m: tuple[float, ...] = (MIDSPAN_M,)) -> BridgeCase:
    """The paper's bridge, track and train at 110 km/h, deflection at midspan."""
    return BridgeCase(SPAN_M, MASS_KG_M, EI_NM2, paper_train(), SPEED_M_S, x_out_m, TRACK)
