"""Trains from the manifest format and the paper's lumping rule (Eqs. 3-5)."""

import tomllib

import numpy as np
import pytest

from pipeline.physics.trains import (
    APPROACH_M,
    Train,
    TrainError,
    load_kinks,
    nodal_loads,
    paper_train,
)


def test_paper_train_lumps_to_the_junction_forces():
    f = paper_train().lumped()
    np.testing.assert_allclose(f.offsets_m, [0, 5, 10, 32, 54, 76, 98, 120, 142, 164])
    np.testing.assert_allclose(f.loads_N / 1e3, [150, 300, 450] + [600] * 6 + [300])
    axles = paper_train().axles()
    assert len(axles.loads_N) == 2 * 2 + 7 * 4
    assert axles.loads_N.sum() == pytest.approx(f.loads_N.sum())


def test_manifest_table_with_repeat(shared_data):
    manifest = tomllib.loads((shared_data / "sample-campaign" / "campaign.toml").read_text())
    train = Train.from_manifest("regional-2L7C", manifest["trains"]["regional-2L7C"])
    assert len(train.vehicles) == 9 and train.length_m == pytest.approx(9 * 22.0)
    f = train.lumped()
    assert len(f.loads_N) == 10  # N vehicles give N + 1 forces
    np.testing.assert_allclose(f.loads_N / 1e3, [400, 800, 650] + [500] * 6 + [250])
    assert train.weights_known


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            {"vehicles": [{"length_m": 5.0, "axle_offsets_m": [1.0]}]},
            r"vehicles\[0\]: missing key 'axle_loads_kN'",
        ),
        (
            {"vehicles": [{"length_m": 5.0, "axle_offsets_m": [6.0], "axle_loads_kN": [1]}]},
            "outside",
        ),
        (
            {"vehicles": [{"length_m": 5.0, "axle_offsets_m": [1.0, 2.0], "axle_loads_kN": [1]}]},
            "2 entries",
        ),
        (
            {
                "vehicles": [
                    {"length_m": 5.0, "axle_offsets_m": [1.0], "axle_loads_kN": [1], "repeat": 0}
                ]
            },
            "repeat",
        ),
        ({"vehicles": [], "colour": "red"}, "unknown key"),
        (
            {
                "vehicles": [{"length_m": 5.0, "axle_offsets_m": [1.0], "axle_loads_kN": [1]}],
                "weights_known": "yes",
            },
            "weights_known",
        ),
    ],
)
def test_bad_train_tables_name_the_key(table, message):
    with pytest.raises(TrainError, match=message):
        Train.from_manifest("t", table)


def test_nodal_loads_conserve_the_force_and_its_moment():
    x = np.linspace(0.0, 20.0, 41)
    f = paper_train().lumped()
    t = np.linspace(0.0, 7.0, 3001)
    u = nodal_loads(f, 30.0, t, x)
    pos = 30.0 * t[None, :] - f.offsets_m[:, None]
    on = (pos >= 0) & (pos <= 20.0)
    a = APPROACH_M
    # away from the approach ramps outside the supports
    clear = ~(((pos > -a) & (pos < 0)) | ((pos > 20.0) & (pos < 20.0 + a))).any(axis=0)
    total = -(f.loads_N[:, None] * on).sum(axis=0)
    moment = -(f.loads_N[:, None] * pos * on).sum(axis=0)
    assert clear.sum() > len(t) // 2
    np.testing.assert_allclose(u.sum(axis=0)[clear], total[clear], atol=1e-6)
    np.testing.assert_allclose((x @ u)[clear], moment[clear], atol=1e-4)


def test_kinks_restore_the_nodal_histories_between_samples_supports_included():
    x = np.linspace(0.0, 20.0, 41)  # h = 0.5 m, not the approach length
    f = paper_train().lumped()
    dt = 7e-3
    t = np.arange(-0.1, 2.0, dt)
    u = nodal_loads(f, 30.0, t, x)
    k = load_kinks(f, 30.0, t, x)
    s = np.linspace(0.0, dt, 9)[1:-1]  # inside each interval
    fine = nodal_loads(f, 30.0, (t[:-1, None] + s).ravel(), x).reshape(len(x), -1, len(s))
    chord = u[:, :-1, None] + (u[:, 1:] - u[:, :-1])[..., None] * s / dt
    # each bend adds slope * weight * ((s - a)_+ - s (dt - a) / dt) to its three nodes
    bend = np.maximum(s - k.offset_s[:, None], 0.0) - s * (dt - k.offset_s[:, None]) / dt
    for c in range(3):
        node = k.node - 1 + c
        keep = (node >= 0) & (node < len(x))
        np.add.at(
            chord,
            (node[keep], k.step[keep]),
            (k.slope_N_s * k.weights[:, c])[keep, None] * bend[keep],
        )
    scale = f.loads_N.max()
    np.testing.assert_allclose(chord, fine, atol=1e-9 * scale)
    assert (k.node == 0).any() and (k.node == -1).any()  # the supports' bends are in it
