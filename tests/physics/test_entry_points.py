"""A user's effect from an installed package (the ``ballast.effects`` entry-point group) is
discovered, listed, put in a model and contract-checked like a built-in one, through the CLI."""

import json
import os

import pytest

from tests.support.cli import run_ballast
from tests.support.effect_plugin import NAME, install_plugin


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    root = tmp_path_factory.mktemp("plugin")
    site = install_plugin(root)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))
    return root, env


def run(env, *args):
    return run_ballast(*args, env=env, timeout=300)


def test_an_installed_effect_is_listed_with_its_declaration(plugin_env):
    _, env = plugin_env
    r = run(env, "effects", "--json")
    assert r.returncode == 0, r.stderr
    listed = {e["name"]: e for e in json.loads(r.stdout)["effects"]}
    assert NAME in listed and "bridge_damping" in listed
    (param,) = listed[NAME]["params"]
    assert param["name"] == "loss" and param["bounds"] == [-0.1, 0.1]


def test_an_installed_effect_in_a_model_is_contract_checked(plugin_env):
    root, env = plugin_env
    model = root / "m.toml"
    model.write_text(f'name = "m"\n[effects.bridge_damping]\n[effects.{NAME}]\n')
    r = run(env, "model", "check", str(model), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["contract"] == {NAME: []}
    assert [e["name"] for e in out["effects"]] == ["bridge_damping", NAME]
    # without the package the same file is refused, naming the effect
    bare = {k: v for k, v in env.items() if k != "PYTHONPATH"}
    r = run(bare, "model", "check", str(model))
    assert r.returncode == 2 and NAME in r.stderr
