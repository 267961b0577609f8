"""Model-version files: defaults filled, version ids, and errors that name the key."""

from pathlib import Path

import pytest

from pipeline.physics import paper
from pipeline.physics.model_file import load_model_version
from schemas.model_spec import ModelFileError

EXAMPLE = """\
name = "base+damping"
parent = "3f2a9c1e"
dx_m = 0.25
[base]
EI_Nm2 = { value = 1.3068e11, fit = false }
[effects.bridge_damping]
zeta = { value = 0.02, fit = true, bounds = [0.0, 0.3] }
[effects.axle_loads]
"""


def write(tmp_path: Path, text: str, name: str = "model.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_example_of_the_architecture_resolves(tmp_path):
    version = load_model_version(write(tmp_path, EXAMPLE))
    assert version.name == "base+damping" and version.parent == "3f2a9c1e"
    assert [cls.name for cls, _ in version.effects] == ["bridge_damping", "axle_loads"]
    model = version.build(paper.paper_case())
    keys = {p.key: p for p in model.parameters}
    assert keys["bridge_damping.zeta"].bounds == (0.0, 0.3)
    assert keys["base.EI_Nm2"].fit is False and keys["base.t_entry_s"].fit is True
    assert model.grid.h == pytest.approx(19.85 / 79)
    assert len(version.version_id) == 8 and int(version.version_id, 16) >= 0


def test_version_id_ignores_name_and_parent_and_fills_defaults(tmp_path):
    a = load_model_version(write(tmp_path, EXAMPLE, "a.toml")).version_id
    renamed = EXAMPLE.replace('"base+damping"', '"other"').replace('parent = "3f2a9c1e"\n', "")
    assert load_model_version(write(tmp_path, renamed, "b.toml")).version_id == a
    implicit = "[effects.elastic_bearings]\n"
    explicit = "[effects.elastic_bearings]\ncompliance_m_N = { value = 2e-10, fit = true, bounds = [0.0, 5e-9] }\n"
    assert (
        load_model_version(write(tmp_path, implicit, "c.toml")).version_id
        == load_model_version(write(tmp_path, explicit, "d.toml")).version_id
    )
    reordered = "[effects.axle_loads]\n[effects.bridge_damping]\nzeta = { value = 0.02, fit = true, bounds = [0.0, 0.3] }\n"
    ordered = "[effects.bridge_damping]\nzeta = { value = 0.02, fit = true, bounds = [0.0, 0.3] }\n[effects.axle_loads]\n"
    assert (
        load_model_version(write(tmp_path, reordered, "e.toml")).version_id
        != load_model_version(write(tmp_path, ordered, "f.toml")).version_id
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[effects.bridge_dampin]\n",
            r"effects\.bridge_dampin: unknown effect 'bridge_dampin'; registered effects: \[.*'bridge_damping'",
        ),
        (
            "[effects.bridge_damping]\nzeta = 1.5\n",
            r"effects\.bridge_damping\.zeta: must be in the range \[0\.0, 1\.0\] 1; got 1\.5",
        ),
        (
            "[effects.bridge_damping]\nzeta = { value = 0.5, bounds = [0.0, 0.3] }\n",
            r"effects\.bridge_damping\.zeta: must be in the range \[0\.0, 0\.3\] 1; got 0\.5",
        ),
        (
            "[effects.bridge_damping]\nzeta = { value = 0.1, bounds = [0.0, 3.0] }\n",
            r"zeta\.bounds: must lie within \[0\.0, 1\.0\]",
        ),
        (
            "[effects.ballast_coupling]\nkf_MPa = 490.0\n",
            r"effects\.ballast_coupling\.kf_MPa: unknown parameter; did you mean 'kf_Pa'\? .*give the value in Pa",
        ),
        (
            '[effects.bridge_damping]\nzeta = { value = 0.02, unit = "1" }\n',
            r"unknown key\(s\) \['unit'\].*units are fixed",
        ),
        ("dx_cm = 25\n", r"unknown key 'dx_cm'; did you mean 'dx_m'\?"),
        ("dx_m = -1\n", r"dx_m: must be > 0 m, got -1"),
        ("[effects.axle_loads]\nn = 1\n", r"axle_loads\.n: unknown parameter; allowed: none"),
        ("[effects.bridge_damping\n", r"not valid TOML"),
        (
            '[effects.bridge_damping]\nzeta = "high"\n',
            r"zeta: expected a finite number, got 'high'",
        ),
    ],
)
def test_bad_model_files_name_the_key_range_and_value(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ModelFileError, match=message) as info:
        load_model_version(path)
    assert str(path) in str(info.value)


def test_unknown_base_parameter_is_named_on_build(tmp_path):
    version = load_model_version(write(tmp_path, "[base]\nEI_kNm2 = 1.0\n"))
    with pytest.raises(
        ModelFileError, match=r"base\.EI_kNm2: unknown base parameter; did you mean 'EI_Nm2'"
    ):
        version.build(paper.paper_case())


def test_plugin_effect_registers_and_resolves(tmp_path):
    (tmp_path / "my_effects.py").write_text(
        "from dataclasses import dataclass\n"
        "from pipeline.physics.effects import Effect, Param, register\n"
        "@register\n@dataclass(frozen=True)\n"
        "class Tilt(Effect):\n"
        "    name = 'test_tilt_plugin'\n    category = 'measurement'\n"
        "    params = (Param('slope_m_s', 'm/s', 0.0, (-1.0, 1.0), 0.0),)\n"
        "    def output(self, t_s, w_m, p):\n        return w_m + p['slope_m_s'] * t_s\n"
    )
    path = write(
        tmp_path, 'plugins = ["my_effects.py"]\n[effects.test_tilt_plugin]\nslope_m_s = 0.5\n'
    )
    version = load_model_version(path)
    assert version.effects[0][0].name == "test_tilt_plugin"
    bad = write(tmp_path, 'plugins = ["missing.py"]\n', "bad.toml")
    with pytest.raises(ModelFileError, match=r"no such module 'missing\.py'"):
        load_model_version(bad)


def test_version_id_fills_base_fit_defaults_and_ignores_the_sign_of_zero(tmp_path):
    a = load_model_version(write(tmp_path, "[base]\nEI_Nm2 = { value = 1.3e11 }\n", "a.toml"))
    b = load_model_version(
        write(tmp_path, "[base]\nEI_Nm2 = { value = 1.3e11, fit = false }\n", "b.toml")
    )
    assert a.version_id == b.version_id
    z = load_model_version(write(tmp_path, "[effects.sensor_drift]\ndrift_m_s = 0.0\n", "z.toml"))
    nz = load_model_version(
        write(tmp_path, "[effects.sensor_drift]\ndrift_m_s = -0.0\n", "nz.toml")
    )
    assert z.version_id == nz.version_id
