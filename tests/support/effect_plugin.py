"""A user's effect package, installed for real with pip into a folder, that registers itself
through the ``ballast.effects`` entry-point group (shared by the CLI tests)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

MODULE = '''
from dataclasses import dataclass

from pipeline.physics.effects import Effect, Param


@dataclass(frozen=True)
class RailPadLoss(Effect):
    """A user's measurement effect from an installed package: the lasers lose a fraction of
    the deflection (for the tests)."""

    name = "laser_loss_ep"
    category = "measurement"
    params = (Param("loss", "1", 0.0, (-0.1, 0.1), 0.0, "fraction of the deflection lost"),)
    summary = "the lasers read w (1 - loss)"
    signature = "scales the whole record"

    def output(self, t_s, w_m, p):
        return w_m * (1.0 - p["loss"])
'''

PYPROJECT = """
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "ballast-effect-plugin-test"
version = "0.1.0"

[project.entry-points."ballast.effects"]
laser_loss_ep = "ballast_effect_plugin_test:RailPadLoss"
"""

NAME = "laser_loss_ep"


def install_plugin(root: Path) -> Path:
    """Build and pip-install the package into ``root / 'site'``; returns that folder (put it on
    ``PYTHONPATH``)."""
    src = root / "plugin_src"
    src.mkdir(parents=True)
    (src / "pyproject.toml").write_text(PYPROJECT)
    (src / "ballast_effect_plugin_test.py").write_text(MODULE)
    site = root / "site"
    subprocess.run(
        [
            sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
            "--target", str(site), str(src),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )  # fmt: skip
    return site
