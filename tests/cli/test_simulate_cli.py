"""``ballast simulate`` on the small demo's store: a calibrated version is simulated at its
calibrated values, aligned to the record; an uncalibrated one at its declared values."""

import json

import numpy as np
import pyarrow.parquet as pq

from ballast.cli import main


def test_a_calibrated_version_is_simulated_at_its_values(small_demo, tmp_path, capsys):
    (p2,) = small_demo.summary["passages"]
    final = p2["steps"][-1]
    out = tmp_path / "p2.parquet"
    argv = ["simulate", "demo-span", "--passage", "P2", "--model", final["model"]]
    assert main([*argv, "--store", str(small_demo.store), "--out", str(out)]) == 0
    assert "aligned to the calibrated record" in capsys.readouterr().out
    table = pq.read_table(out)
    meta = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    assert meta["model_version"] == final["model_version"] and meta["aligned_to_record"] == "True"
    values = json.loads(meta["values"])
    for key, fitted in final["params"].items():
        assert values[key] == fitted["value"], key
    lasers = [c for c in table.column_names if c.startswith("w_m_")]
    assert table.column_names[0] == "t_s" and len(lasers) == 2
    t = table["t_s"].to_numpy()
    assert np.all(np.diff(t) > 0) and t[0] < 0 < t[-1]  # from before the train's entry
    w = table[lasers[0]].to_numpy()
    assert -5e-3 < w.min() < -1e-4  # a midspan deflection under a freight train: sub-mm to mm


def test_an_uncalibrated_version_starts_at_its_declared_values(small_demo, tmp_path, capsys):
    model = tmp_path / "m.toml"
    model.write_text('name = "fresh"\n[effects.bridge_damping]\nzeta = 0.031\n')
    out = tmp_path / "fresh.parquet"
    argv = ["simulate", "demo-span", "--passage", "P2", "--model", str(model)]
    assert main([*argv, "--store", str(small_demo.store), "--out", str(out)]) == 0
    assert "not calibrated: t_entry at 0" in capsys.readouterr().out
    meta = pq.read_table(out).schema.metadata
    values = json.loads(meta[b"values"])
    assert values["bridge_damping.zeta"] == 0.031 and values["base.t_entry_s"] == 0.0
