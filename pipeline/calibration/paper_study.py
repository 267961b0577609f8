"""The paper's sensitivity study (its Table 4) redone with the corrected physics.

Sobol indices of the ballast stiffness ``k_f``, its damping ``c_f``, the bridge's ``EI`` and the
train speed, over the ranges of Table 2, for the peak midspan deflection and for the Eq. 19
cosine against a reference record simulated at the paper's optimum (Eq. 26).  The paper's own
model has no structural damping of the bridge (its damping is the ballast's), and so has this
one; the speed enters as ``speed_error.speed_factor`` on the 110 km/h of Table 3, over
50-200 km/h.  The paper left the speed out of its correlation study; here it is in both.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pipeline.calibration.sensitivity import Correlation, Peak, SobolResult, sobol_indices
from pipeline.calibration.space import ParameterSpace
from pipeline.physics import paper
from pipeline.physics.model import FAST, Model
from pipeline.physics.trains import clearing_time_s

#: Table 2 ranges (SI): k_f 6-600 MPa, c_f 0.1-100 MPa s, EI +- 50 %, speed 50-200 km/h.
TABLE2 = {
    "ballast_coupling.kf_Pa": (6e6, 600e6),
    "ballast_coupling.cf_Pas": (0.1e6, 100e6),
    "base.EI_Nm2": (0.5 * paper.EI_NM2, 1.5 * paper.EI_NM2),
    "speed_error.speed_factor": (50.0 / 110.0, 200.0 / 110.0),
}
#: Where the paper's Table 4 puts each parameter (S1 %, ST %) for the peak and the correlation.
PAPER_TABLE4 = {
    "peak": {
        "ballast_coupling.kf_Pa": (38.56, 41.34),
        "ballast_coupling.cf_Pas": (20.31, 22.34),
        "base.EI_Nm2": (40.26, 45.12),
        "speed_error.speed_factor": (0.89, 1.23),
    },
    "correlation": {
        "ballast_coupling.kf_Pa": (39.72, 39.61),
        "ballast_coupling.cf_Pas": (33.65, 34.67),
        "base.EI_Nm2": (38.23, 39.34),
    },
}
T_ENTRY_S = 0.5


def paper_model(dx_m: float = paper.DX_M) -> Model:
    """The paper's bridge, track and train with the ballast layer at the Eq. 26 optimum."""
    return Model(
        paper.paper_case(),
        [
            ("ballast_coupling", {"kf_Pa": paper.KF_PA, "cf_Pas": paper.CF_PAS}),
            "speed_error",
        ],
        dx_m=dx_m,
    )


def study_axis(model: Model, fs_hz: float) -> np.ndarray:
    """A time axis long enough for the slowest train of Table 2 to clear the span, plus 1 s."""
    slowest = model.case.speed_m_s * TABLE2["speed_error.speed_factor"][0]
    t_end = T_ENTRY_S + clearing_time_s(model.load_case().forces, slowest, model.case.span_m)
    return np.arange(0.0, t_end + 1.0, 1.0 / fs_hz)


def table4(
    n: int = 1024,
    *,
    seed: int = 0,
    fs_hz: float = 200.0,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> SobolResult:
    """Sobol S1 and ST for the peak and the correlation, ``n (2 D + 2)`` runs of the paper's
    model on the truncated exact solver (:data:`~pipeline.physics.model.FAST`)."""
    model = paper_model()
    t = study_axis(model, fs_hz)
    fixed = {"base.t_entry_s": T_ENTRY_S}
    reference = model.simulate(t, model.values(fixed))[0]
    space = ParameterSpace.from_model(model, list(TABLE2), TABLE2)
    return sobol_indices(
        model.with_truncation(FAST),
        space,
        t,
        {"peak": Peak(), "correlation": Correlation(reference)},
        n=n,
        seed=seed,
        fixed=fixed,
        workers=workers,
        progress=progress,
    )
