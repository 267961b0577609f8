"""Sobol study of the paper's case (a small-N Table 4), the parameter space, and the
bootstrap uncertainty against the curvature."""

import numpy as np
import pytest

from pipeline.calibration.fit import calibrate
from pipeline.calibration.paper_study import TABLE2, paper_model, table4
from pipeline.calibration.space import ParameterSpace
from pipeline.synth.campaign import PassageSpec
from tests.support.synthetic import fit_model, noisy_record, truth_passage


def test_table4_ballast_layer_does_not_move_peak_or_cosine():
    r = table4(64, workers=1)
    assert r.runs == 64 * 10
    for out in ("peak", "correlation"):
        # over the whole Table 2 box k_f and c_f move the record by < 6.1e-4 of its peak
        # (docs/physics.md) while EI (+-50 %) moves the peak by tens of percent: their share
        # of the variance is below (6.1e-4 / 0.1)^2 ~ 4e-5
        for k in ("ballast_coupling.kf_Pa", "ballast_coupling.cf_Pas"):
            assert r.indices[out][k]["ST"] < 4e-5
    assert r.indices["peak"]["base.EI_Nm2"]["ST"] > 0.5
    assert r.indices["correlation"]["speed_error.speed_factor"]["ST"] > 0.5


def test_space_from_the_declarations():
    m = paper_model()
    space = ParameterSpace.from_model(m, list(TABLE2), TABLE2)
    p = space.salib_problem()
    assert p["num_vars"] == 4 and p["names"] == list(TABLE2)
    assert p["bounds"][0] == [6e6, 600e6]
    x = np.array([0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(space.to_unit(space.from_unit(x)), x)
    with pytest.raises(KeyError, match="unknown parameter"):
        ParameterSpace.from_model(m, ["ballast_coupling.kf_MPa"])
    with pytest.raises(ValueError, match="lower < upper"):
        ParameterSpace.from_model(m, ["base.EI_Nm2"], {"base.EI_Nm2": (2e11, 1e11)})


def test_bootstrap_and_curvature_agree_for_white_noise():
    passage = PassageSpec("P1", 110.0, effects=(("bridge_damping", {"zeta": 0.025}),))
    t, w = truth_passage(passage)
    rec, _ = noisy_record(t, w, 7)
    model = fit_model(passage, ["bridge_damping"], rec)
    curv = calibrate(model, rec, method="local", identify=False)
    boot = calibrate(
        model, rec, method="local", identify=False, uncertainty="bootstrap", n_bootstrap=20
    )
    for k in curv.fitted:
        assert boot.values[k] == pytest.approx(curv.values[k], rel=1e-9)
        # 20 replicates: the bootstrap sigma has about 16 % sampling error
        assert 0.5 < boot.std[k] / curv.std[k] < 2.0, k
