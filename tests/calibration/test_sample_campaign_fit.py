"""base + bridge_damping against ../shared/data/sample-campaign (an independent FE code):
the passages are explained to the laser noise, EI and the entry time come back."""

import json

import numpy as np
import pytest

from pipeline.calibration.fit import calibrate
from pipeline.calibration.objectives import cosine_eq19, error_eq25, noise_floor
from pipeline.ingest.campaign import read_campaign
from pipeline.ingest.cbox import parse_utc_ns
from pipeline.ingest.records import datetime_ns
from pipeline.physics.assembly import Beam
from pipeline.physics.effects import ParamSetting
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import Train
from pipeline.signal.passage import PassageError, passage_record
from tests.conftest import SHARED_DATA


@pytest.fixture(scope="module")
def campaign():
    folder = SHARED_DATA / "sample-campaign"
    if not folder.is_dir():
        pytest.skip(f"shared test data not found at {folder}")
    return read_campaign(folder), json.loads(
        (SHARED_DATA / "sample-campaign.truth.json").read_text()
    )


def record_of(c, pid, window=True):
    m = c.manifest
    lasers = {x.id: x for x in m.lasers}
    p = next(p for p in m.passages if p.id == pid)
    ss = [s for s in c.streams if s.meta.get("passage") == pid]
    win = (datetime_ns(p.start), datetime_ns(p.end)) if window else None
    rec = passage_record(
        [s.t_ns for s in ss],
        [s.value for s in ss],
        [lasers[s.sensor_id].y_m for s in ss],
        [lasers[s.sensor_id].sign for s in ss],
        [lasers[s.sensor_id].x_m for s in ss],
        window_ns=win,
    )
    return p, rec


@pytest.mark.parametrize("pid", ["P1", "P2"])
def test_base_plus_damping_explains_the_passage_to_the_noise(campaign, pid):
    c, truth = campaign
    m = c.manifest
    p, rec = record_of(c, pid)
    train = Train.from_manifest(p.train, m.trains[p.train].model_dump())
    track = Beam(m.bridge.track.mass_per_length_kg_m, m.bridge.track.EI_Nm2)
    ei0 = 1.30e11  # about what beam updating gives from the ambient record
    case = BridgeCase(
        m.bridge.span_m,
        m.bridge.mass_per_length_kg_m,
        ei0,
        train,
        p.speed_kmh / 3.6,
        (rec.x_m,),
        track,
    )
    model = Model(
        case, ["bridge_damping"], base={"EI_Nm2": ParamSetting(ei0, True, (0.65e11, 1.95e11))}
    )
    cal = calibrate(model, rec)
    assert cal.error < 1.5 * cal.noise_floor
    assert cal.values["base.EI_Nm2"] == pytest.approx(truth["structure"]["EI"], rel=1e-3)
    entry = (parse_utc_ns(truth["passages"][pid]["t_front_at_x0_utc"], "") - rec.t0_ns) / 1e9
    assert cal.values["base.t_entry_s"] == pytest.approx(entry, abs=1e-3)
    assert cal.correlation > 0.999
    assert 0.0 < cal.values["bridge_damping.zeta"] < 0.05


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
