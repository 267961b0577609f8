"""base + bridge_damping against ../shared/data/sample-campaign (an independent FE code):
the passages are explained to the laser noise, alone and jointly; EI and the entry time come
back; the damping agrees with a model-free estimate from the record's own free vibration.

The passages' damping is 1.8 % at the first mode (the truth file's ``passage_damping_zeta``: the
FE run applied only the mass-proportional part of its nominal 2 % Rayleigh damping); the
records' free decay after the train has left (a damped sine fitted to the tail, no bridge model
involved) gives 1.83 +- 0.02 % (P1) and 1.82 +- 0.02 % (P2) (docs/calibration.md).
"""

import json

import numpy as np
import pytest
import scipy.optimize

from pipeline.calibration.fit import calibrate, calibrate_joint
from pipeline.calibration.objectives import cosine_eq19, error_eq25, noise_floor
from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.cbox import parse_utc_ns
from pipeline.physics.effects import ParamSetting
from pipeline.physics.model import BridgeCase, Model
from pipeline.signal.passage import PassageError, campaign_record, passage_record
from tests.conftest import SHARED_DATA


@pytest.fixture(scope="module")
def campaign():
    folder = SHARED_DATA / "sample-campaign"
    if not folder.is_dir():
        pytest.skip(f"shared test data not found at {folder}")
    return read_campaign(folder), json.loads(
        (SHARED_DATA / "sample-campaign.truth.json").read_text()
    )


def record_of(c, pid):
    return next(p for p in c.manifest.passages if p.id == pid), campaign_record(c, pid)


def model_of(c, p, rec):
    ei0 = 1.30e11  # about what beam updating gives from the ambient record
    case = BridgeCase.for_passage(c.manifest, p.id, ei0, (rec.x_m,))
    return Model(
        case, ["bridge_damping"], base={"EI_Nm2": ParamSetting(ei0, True, (0.65e11, 1.95e11))}
    )


def free_decay_zeta(rec, t_from_s):
    """Damping ratio (and its standard deviation) of a damped sine plus a constant fitted to
    the record after ``t_from_s``: no bridge model, no train."""
    sel = (rec.t_s > t_from_s) & np.isfinite(rec.w_m)
    tt, y = rec.t_s[sel] - t_from_s, rec.w_m[sel]

    def resid(p):
        a, b, z, f, c = p
        wn = 2 * np.pi * f
        wd = wn * np.sqrt(1 - z * z)
        return np.exp(-z * wn * tt) * (a * np.cos(wd * tt) + b * np.sin(wd * tt)) + c - y

    r = scipy.optimize.least_squares(resid, [1e-5, 1e-5, 0.02, 8.6, 0.0], x_scale="jac")
    s2 = r.fun @ r.fun / (len(y) - 5)
    return r.x[2], float(np.sqrt(np.linalg.inv(r.jac.T @ r.jac)[2, 2] * s2))


@pytest.fixture(scope="module")
def calibrated(campaign):
    c, _ = campaign
    out = {}
    for pid in ("P1", "P2"):
        p, rec = record_of(c, pid)
        model = model_of(c, p, rec)
        out[pid] = (p, rec, model, calibrate(model, rec))
    return out


@pytest.mark.parametrize("pid", ["P1", "P2"])
def test_base_plus_damping_explains_the_passage_to_the_noise(campaign, calibrated, pid):
    _, truth = campaign
    p, rec, model, cal = calibrated[pid]
    assert cal.error < 1.5 * cal.noise_floor
    # docs/calibration.md: EI within 1e-4 of the truth (its standard deviation is 2-3e-5)
    assert cal.values["base.EI_Nm2"] == pytest.approx(truth["structure"]["EI"], rel=1e-4)
    entry = (parse_utc_ns(truth["passages"][pid]["t_front_at_x0_utc"], "") - rec.t0_ns) / 1e9
    assert abs(cal.values["base.t_entry_s"] - entry) < max(1e-4, 3 * cal.std["base.t_entry_s"])
    assert cal.correlation > 0.999
    assert all(v.identifiable for v in cal.verdicts.values()), [
        v.reason for v in cal.verdicts.values()
    ]
    # the train has left the span 0.3 s before the model-free fit starts
    speed = p.speed_kmh / 3.6
    clear = cal.values["base.t_entry_s"] + (model.case.train.length_m + model.case.span_m) / speed
    z_free, z_free_std = free_decay_zeta(rec, clear + 0.3)
    z, z_std = cal.values["bridge_damping.zeta"], cal.std["bridge_damping.zeta"]
    assert abs(z - z_free) < 3 * np.hypot(z_std, z_free_std)
    assert abs(z - truth["model"]["passage_damping_zeta"]) < 3 * z_std


def test_joint_calibration_over_both_passages(calibrated):
    models = [calibrated[p][2] for p in ("P1", "P2")]
    records = [calibrated[p][1] for p in ("P1", "P2")]
    joint = calibrate_joint(models, records)
    assert joint.shared == ["base.EI_Nm2", "bridge_damping.zeta"]
    for cal in joint.passages:
        assert cal.error < 1.5 * cal.noise_floor
    # the shared damping is about the inverse-variance mean of the single-passage values,
    # and better determined than either
    singles = [calibrated[p][3] for p in ("P1", "P2")]
    key = "bridge_damping.zeta"
    w = np.array([1 / s.std[key] ** 2 for s in singles])
    mean = float(np.sum(w * [s.values[key] for s in singles]) / w.sum())
    assert abs(joint.values[key] - mean) < 3 * joint.std[key]
    assert joint.std[key] <= min(s.std[key] for s in singles)


def test_objectives_and_noise_floor():
    rng = np.random.default_rng(0)
    w = -np.sin(np.linspace(0, np.pi, 20000)) * 1e-3
    noisy = w + 2e-6 * rng.standard_normal(w.size)
    # a perfect model leaves the noise: the Eq. 25 error equals the floor within its sampling error
    assert error_eq25(noisy, w) == pytest.approx(noise_floor(noisy, 2e-6), rel=0.02)
    assert cosine_eq19(w, 2 * w) == pytest.approx(1.0)


def test_passage_errors(campaign):
    c, _ = campaign
    m = c.manifest
    lasers = {x.id: x for x in m.lasers}
    ss = [s for s in c.streams if s.meta.get("passage") == "P1"]
    args = (
        [s.t_ns for s in ss],
        [np.full(len(s), np.nan) for s in ss],
        [lasers[s.sensor_id].y_m for s in ss],
        [1, 1],
        [9.925, 9.925],
    )
    with pytest.raises(PassageError, match="all NaN"):
        passage_record(*args)
    quiet_only = (ss[0].t_ns[0], ss[0].t_ns[0] + 2_000_000_000)
    _, rec = record_of(c, "P1")
    empty = passage_record(
        [s.t_ns for s in ss],
        [s.value for s in ss],
        [-1.2, 1.2],
        [1, 1],
        [9.925, 9.925],
        window_ns=quiet_only,
    )
    with pytest.raises(PassageError, match="holds no train"):
        empty.entry_guess_s()
    assert rec.noise_std_m < 3e-6
