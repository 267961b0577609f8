"""The next model version as ``ballast model add`` and the demo's loop write it
(pipeline/diagnosis/loop.py): the parent's effects kept in order plus the new one, the parent's
id recorded, plugin paths made relative to the new file, and refusals that name the problem."""

import pytest

from pipeline.diagnosis.loop import add_effect, version_from_text
from pipeline.physics.model_file import load_model_version
from schemas.model_spec import ModelFileError


def test_child_keeps_the_parent_and_records_it(tmp_path):
    parent_path = tmp_path / "base.toml"
    parent_path.write_text(
        'name = "base"\n[base]\nEI_Nm2 = { fit = true }\n'
        "[effects.bridge_damping]\nzeta = { value = 0.03, fit = false }\n"
    )
    parent = load_model_version(parent_path)
    out = tmp_path / "sub" / "next.toml"
    child, text = add_effect(parent, "sensor_drift", out)
    assert child.parent == parent.version_id
    assert child.name == "base+sensor_drift"
    assert [c.name for c, _ in child.effects] == ["bridge_damping", "sensor_drift"]
    damping = dict(child.effects[0][1])["zeta"]
    assert damping.value == 0.03 and damping.fit is False
    assert all(s.fit for s in child.effects[1][1].values())
    assert child.spec.base["EI_Nm2"].fit is True
    out.parent.mkdir()
    out.write_text(text)
    assert load_model_version(out).version_id == child.version_id
    assert version_from_text(text, out).version_id == child.version_id


def test_plugins_are_made_relative_to_the_new_file(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "fx.py").write_text("")
    parent_path = sub / "base.toml"
    parent_path.write_text('name = "base"\nplugins = ["fx.py"]\n')
    parent = load_model_version(parent_path)
    child, text = add_effect(parent, "bridge_damping", tmp_path / "child.toml")
    assert 'plugins = ["sub/fx.py"]' in text and child.spec.plugins == ("sub/fx.py",)
    # plugins load only from the model file's folder or below (docs/ingest.md)
    with pytest.raises(ModelFileError, match=r"'\.\./fx\.py' is outside the model file's folder"):
        add_effect(parent, "bridge_damping", sub / "deeper" / "child.toml")


def test_unknown_and_duplicate_effects_are_refused(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('name = "m"\n[effects.bridge_damping]\n')
    parent = load_model_version(p)
    with pytest.raises(ModelFileError, match="sensor_drift"):
        add_effect(parent, "sensor_drfit", tmp_path / "x.toml")
    with pytest.raises(ModelFileError, match="already has 'bridge_damping'"):
        add_effect(parent, "bridge_damping", tmp_path / "x.toml")


def test_a_pair_verdict_adds_both_effects(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('name = "m"\n[effects.axle_loads]\n')
    parent = load_model_version(p)
    child, _ = add_effect(parent, "bridge_damping+elastic_bearings", tmp_path / "x.toml")
    assert [c.name for c, _ in child.effects] == [
        "axle_loads",
        "bridge_damping",
        "elastic_bearings",
    ]
    assert child.name == "m+bridge_damping+elastic_bearings"
    assert all(s.fit for _, settings in child.effects[1:] for s in settings.values())
    with pytest.raises(ModelFileError, match="already has 'axle_loads'"):
        add_effect(parent, "bridge_damping+axle_loads", tmp_path / "y.toml")
