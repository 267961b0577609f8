"""Issue 25: options refused where they are parsed, and model files that ``model check`` and
``calibrate`` refuse alike before the first simulation.

``ballast.cli.main`` over one store holding the tiny campaign (a real ``ballast`` process for
the plugins, which could end it): each bad option or model ends with exit 2 naming the option
(argparse's ``argument --i``), or the model file and its key (or the plugin's file), never an
internal error or a traceback, and every table of the store at the version it had before.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import pytest

from ballast.cli import main
from storage.delta import TABLES, Store
from tests.support.campaigns import write_tiny_campaign
from tests.support.cli import run_ballast


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A store holding the tiny campaign, ingested once for the module."""
    root = tmp_path_factory.mktemp("options")
    campaign = write_tiny_campaign(root)
    r = run_ballast("ingest", str(campaign), "--store", str(root / "store"))
    assert r.returncode == 0, r.stderr
    return root / "store"


def versions(store_dir: Path) -> dict[str, int | None]:
    """Every table's Delta version (``None``: the table was never written)."""
    store = Store(store_dir)
    return {t: store.version(t) for t in TABLES}


def in_process(capsys, *argv: str) -> tuple[int, str, str]:
    """``ballast ARGV`` through ``main`` (argparse's exit is its ``SystemExit``)."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def in_subprocess(capsys, *argv: str) -> tuple[int, str, str]:
    """``python -m ballast ARGV``."""
    r = run_ballast(*argv)
    return r.returncode, r.stdout, r.stderr


def refused(store_dir: Path, run, *argv: str, named: tuple[str, ...]) -> str:
    """Run ``ballast ARGV`` with ``run``; assert exit 2 naming every text of ``named``,
    nothing on stdout, no traceback or internal error, and every table at its previous
    version."""
    before = versions(store_dir)
    code, out, err = run(*argv)
    assert code == 2, (code, out, err)
    assert "Traceback" not in err and "internal error" not in err, err
    for text in named:
        assert text in err, (text, err)
    assert out == ""
    assert versions(store_dir) == before
    return err


# --- options: argparse names the option and exits 2 before any work ---

MODEL = "m.toml"  # never read: the option is refused before the model file is opened

OPTION_CASES = {
    "oma --i 0": (["oma", "tiny", "--i", "0"], "argument --i: must be at least 1, got 0"),
    "oma --order -3": (["oma", "tiny", "--order", "-3"], "argument --order: must be at least 1"),
    "oma --f-max nan": (["oma", "tiny", "--f-max", "nan"], "argument --f-max: expected a finite"),
    "oma --f-min 0": (["oma", "tiny", "--f-min", "0"], "argument --f-min: must be above 0"),
    "update-beam --modes 0": (
        ["update-beam", "tiny", "--modes", "1", "0"],
        "argument --modes: must be at least 1, got 0",
    ),
    "velocity-study --speeds 5 100 0": (
        ["velocity-study", "--speeds", "5", "100", "0"],
        "argument --speeds: must be above 0, got 0",
    ),
    "velocity-study --speeds 100 5 5": (
        ["velocity-study", "--speeds", "100", "5", "5"],
        "argument --speeds: TO (5) must be above FROM (100)",
    ),
    "velocity-study --speeds 5 10 50": (
        ["velocity-study", "--speeds", "5", "10", "50"],
        "argument --speeds: STEP (50) must be at most TO - FROM (5)",
    ),
    "velocity-study --zeta -0.5": (
        ["velocity-study", "--zeta", "0.02", "-0.5"],
        "argument --zeta: a damping ratio is at least 0 and below 1, got -0.5",
    ),
    "report --velocity-step 0": (
        ["report", "tiny", "--out", "r.html", "--velocity-step", "0"],
        "argument --velocity-step: must be above 0, got 0",
    ),
    "calibrate --seed -1": (
        ["calibrate", "tiny", "--passage", "P1", "--model", MODEL, "--seed", "-1"],
        "argument --seed: must be at least 0, got -1",
    ),
    "sensitivity --n 3": (
        ["sensitivity", "tiny", "--passage", "P1", "--model", MODEL, "--n", "3"],
        "argument --n: must be a power of 2 of at least 2, got 3",
    ),
    "sensitivity --workers 0": (
        ["sensitivity", "tiny", "--passage", "P1", "--model", MODEL, "--workers", "0"],
        "argument --workers: must be at least 1, got 0",
    ),
    "demo --sobol-n 0": (["demo", "--sobol-n", "0"], "argument --sobol-n: must be at least 1"),
    "demo --ambient-minutes -1": (
        ["demo", "--ambient-minutes", "-1"],
        "argument --ambient-minutes: must be above 0, got -1",
    ),
    "demo --velocity-step 0": (
        ["demo", "--velocity-step", "0"],
        "argument --velocity-step: must be above 0",
    ),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_a_bad_option_is_exit_2_naming_it(store, tmp_path, capsys, case):
    argv, expected = OPTION_CASES[case]
    out = tmp_path / "demo"
    if argv[0] == "demo":
        argv = [*argv, "--out", str(out)]
    elif argv[0] != "velocity-study":
        argv = [*argv, "--store", str(store)]
    refused(store, partial(in_process, capsys), *argv, named=(expected,))
    assert not out.exists()  # the demo made nothing


# --- model files: `model check` and `calibrate` refuse the same, before any simulation ---

EXITS = "import sys\nsys.exit(0)\n"
RAISES = "raise RuntimeError('boom at import')\n"

MODEL_CASES = {
    # a grid far finer than the default: the dense matrices would need petabytes
    "dx_m = 1e-6": ("dx_m = 1e-6\n", None, ("dx_m: 1e-06 m over the", "PiB", "use dx_m >=")),
    "EI bounds of zero width": (
        "[base]\nEI_Nm2 = { value = 1e10, fit = true, bounds = [1e10, 1e10] }\n",
        None,
        ("base.EI_Nm2.bounds: [1e+10, 1e+10] has no width",),
    ),
    "an effect's bounds of zero width": (
        "[effects.bridge_damping]\nzeta = { value = 0.02, fit = true, bounds = [0.02, 0.02] }\n",
        None,
        ("effects.bridge_damping.zeta.bounds: [0.02, 0.02] has no width",),
    ),
    "EI_Nm2 = 1e30": ("[base]\nEI_Nm2 = 1e30\n", None, ("base.EI_Nm2: 1e+30 N m^2 is outside",)),
    "a plugin that calls sys.exit(0)": (
        'plugins = ["fx_exit.py"]\n',
        ("fx_exit.py", EXITS),
        ("plugins: importing 'fx_exit.py'", "fx_exit.py) called sys.exit(0)"),
    ),
    "a plugin that raises": (
        'plugins = ["fx_raise.py"]\n',
        ("fx_raise.py", RAISES),
        ("plugins: importing 'fx_raise.py'", "failed: RuntimeError('boom at import')"),
    ),
}


def _runner(capsys, case: str):
    """In a subprocess for a plugin (its ``sys.exit`` must not end pytest), else in process."""
    return partial(in_subprocess if "plugin" in case else in_process, capsys)


def _model(folder: Path, case: str) -> tuple[Path, tuple[str, ...]]:
    text, plugin, named = MODEL_CASES[case]
    if plugin is not None:
        (folder / plugin[0]).write_text(plugin[1])
    path = folder / "model.toml"
    path.write_text(text)
    return path, (f"{path}: ", *named)


@pytest.mark.parametrize("case", sorted(MODEL_CASES))
def test_model_check_refuses_what_calibrate_refuses(store, tmp_path, capsys, case):
    path, named = _model(tmp_path, case)
    refused(store, _runner(capsys, case), "model", "check", str(path), named=named)


@pytest.mark.parametrize("case", sorted(MODEL_CASES))
def test_calibrate_refuses_the_model_before_its_first_simulation(store, tmp_path, capsys, case):
    path, named = _model(tmp_path, case)
    argv = ["calibrate", "tiny", "--passage", "P1", "--model", str(path), "--store", str(store)]
    refused(store, _runner(capsys, case), *argv, named=named)
    assert not list(store.glob("figures/tiny/P1-*"))  # no calibration figure either


def test_a_default_grid_and_sensible_bounds_pass_model_check(tmp_path, capsys):
    path = tmp_path / "ok.toml"
    path.write_text(
        "dx_m = 0.5\n[base]\nEI_Nm2 = { value = 1.3e11, fit = true, bounds = [6e10, 2e11] }\n"
    )
    code, _, err = in_process(capsys, "model", "check", str(path))
    assert code == 0, err
