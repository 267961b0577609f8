"""Bad input and a hostile environment through ``ballast.cli.main``: exit 2 with a message
naming the file or key, never a traceback, every table at its previous version; an internal
error is exit 1 with a one-line message and the traceback in a log file."""

import errno
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ballast.cli import main
from storage.delta import Store
from tests.conftest import SHARED_DATA
from tests.support.bad_campaigns import SAMPLE, TINY, corpus

TABLES = ("accel", "laser", "qa", "runs")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(store_dir: Path) -> dict:
    store = Store(store_dir)
    return {t: (store.version(t), store.read(t).num_rows) for t in TABLES}


@pytest.fixture
def ingested(tiny_campaign, tmp_path, capsys):
    """The tiny campaign ingested once; (campaign folder, store folder, table snapshot)."""
    store = tmp_path / "store"
    assert run(capsys, "ingest", tiny_campaign, "--store", store)[0] == 0
    return tiny_campaign, store, snapshot(store)


def _refused(capsys, argv, expected: str, store: Path | None = None, before=None) -> str:
    code, out, err = run(capsys, *argv)
    assert code == 2, (out, err)
    assert expected in err, err
    assert "Traceback" not in err and out == ""
    if store is not None:
        assert snapshot(store) == before
    return err


def test_a_store_path_that_is_a_file(tiny_campaign, tmp_path, capsys):
    f = tmp_path / "not-a-store"
    f.write_text("x")
    _refused(capsys, ["ingest", tiny_campaign, "--store", f], f"--store {f}: is a file")
    _refused(capsys, ["ingest", tiny_campaign, "--store", f / "s"], f"{f} is a file")
    _refused(capsys, ["report", "tiny", "--store", f, "--out", tmp_path / "r.html"], "is a file")
    assert f.read_text() == "x"


def test_a_file_name_too_long(ingested, tmp_path, capsys):
    campaign, store, before = ingested
    long = tmp_path / ("c" * 300)
    err = _refused(capsys, ["ingest", long, "--store", store], "file name too long", store, before)
    assert "(3" in err  # the name is shortened, its length given
    _refused(capsys, ["ingest", campaign, "--store", tmp_path / ("s" * 300)], "file name too long")


def test_an_absurd_speed_is_refused_naming_the_key(ingested, capsys):
    campaign, store, before = ingested
    toml = campaign / "campaign.toml"
    toml.write_text(toml.read_text().replace("speed_kmh = 100.0", "speed_kmh = 1e308"))
    _refused(capsys, ["ingest", campaign, "--store", store], "passages[0].speed_kmh", store, before)


def test_an_internal_error_is_a_log_file_not_a_traceback(
    tiny_campaign, tmp_path, capsys, monkeypatch
):
    import ballast.commands.ingest as cmd

    def broken(store, folder):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cmd, "ingest_folder", broken)
    monkeypatch.setenv("BALLAST_LOG_DIR", str(tmp_path / "logs"))
    code, _, err = run(capsys, "ingest", tiny_campaign, "--store", tmp_path / "s")
    assert code == 1 and "Traceback" not in err
    assert "internal error: ZeroDivisionError: float division by zero" in err
    (log,) = (tmp_path / "logs").glob("crash-*.log")
    assert str(log) in err
    text = log.read_text()
    assert "Traceback" in text and "in broken" in text


def test_an_os_error_from_inside_a_command_is_exit_2(tiny_campaign, tmp_path, capsys, monkeypatch):
    import ballast.commands.ingest as cmd

    def full(store, folder):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "s" / "x"))

    monkeypatch.setattr(cmd, "ingest_folder", full)
    err = _refused(capsys, ["ingest", tiny_campaign, "--store", tmp_path / "s"], "no space left")
    assert str(tmp_path / "s" / "x") in err and "re-run" in err


# --- a real file system that is full or read-only (a tmpfs; skipped where mount is denied) ---


@pytest.fixture
def tmpfs(tmp_path):
    """A mounted tmpfs and a function that remounts it with new options."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mnt)], check=False)
    if r.returncode != 0:
        pytest.skip("mounting a tmpfs is not permitted here")

    def remount(opts: str) -> None:
        subprocess.run(["mount", "-o", f"remount,{opts}", str(mnt)], check=True)

    yield mnt, remount
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _used_kb(mnt: Path) -> int:
    out = subprocess.run(["df", "-k", "--output=used", str(mnt)], capture_output=True, text=True)
    return int(out.stdout.split()[-1])


def _change(campaign: Path) -> None:
    csv = campaign / "laser" / "p2.csv"
    lines = csv.read_text().splitlines()
    lines[100] = lines[100].rsplit(";", 1)[0] + ";no target"
    csv.write_text("\n".join(lines) + "\n")


def test_a_read_only_store_is_refused_before_the_work(tiny_campaign, tmpfs, capsys):
    mnt, remount = tmpfs
    store = mnt / "store"
    assert run(capsys, "ingest", tiny_campaign, "--store", store)[0] == 0
    before = snapshot(store)
    _change(tiny_campaign)
    remount("ro")
    _refused(
        capsys,
        ["ingest", tiny_campaign, "--store", store],
        f"--store {store}: {store} is read-only; nothing was computed",
        store,
        before,
    )


def test_a_full_disk_leaves_the_store_whole_and_a_rerun_completes(tiny_campaign, tmpfs, capsys):
    mnt, remount = tmpfs
    store = mnt / "store"
    assert run(capsys, "ingest", tiny_campaign, "--store", store)[0] == 0
    before = snapshot(store)
    _change(tiny_campaign)
    remount(f"size={_used_kb(mnt) + 64}k")  # room for a little, not for a new version
    _refused(capsys, ["ingest", tiny_campaign, "--store", store], "no space left", store, before)
    assert not list(store.rglob("*.tmp"))
    remount("size=64m")
    code, out, err = run(capsys, "ingest", tiny_campaign, "--store", store)
    assert code == 0, err
    assert "changed since the last ingest: laser/p2.csv" in out
    runs = Store(store).read("runs").to_pylist()
    assert len(runs) == 2  # the failed run left no row


# --- model files: broken models and plugins that would run code from elsewhere ---

NAN_EFFECT = """
from dataclasses import dataclass

import numpy as np

from pipeline.physics.effects import Effect, Param, register


@register
@dataclass(frozen=True)
class {cls}(Effect):
    name = "{name}"
    category = "measurement"
    params = (Param("gain", "1", 1.0, (0.5, 1.5), 1.0, "a gain"),)

    def output(self, t_s, w_m, p):
        return w_m * np.nan
"""

MARKER = """
from pathlib import Path
Path(__file__).with_suffix(".ran").write_text("this module ran")
"""


def _model(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "[base]\nEI_kNm2 = 1.3e8\n",
            "base.EI_kNm2: unknown base parameter; did you mean 'EI_Nm2'",
        ),
        ("[base]\nEI_Nm2 = -5\n", "base.EI_Nm2: must be > 0, got -5.0"),
        ("[base]\nEI_Nm2 = { bounds = [0, 2e11] }\n", "base.EI_Nm2.bounds: the low bound"),
    ],
)
def test_model_check_refuses_a_broken_base(tmp_path, capsys, text, expected):
    path = _model(tmp_path, text)
    _refused(capsys, ["model", "check", path], f"{path}: {expected}")


def test_model_check_refuses_an_effect_whose_output_is_nan(tmp_path, capsys):
    (tmp_path / "nan_fx.py").write_text(NAN_EFFECT.format(cls="NanCheck", name="nan_check_fx"))
    path = _model(tmp_path, 'plugins = ["nan_fx.py"]\n[effects.nan_check_fx]\n')
    err = _refused(capsys, ["model", "check", path], "break the contract")
    assert "nan_check_fx: the response with it at its defaults is not finite" in err


def test_a_nan_effect_stops_calibration_naming_it(tmp_path):
    from ballast.cli import BAD_INPUT
    from pipeline.calibration.fit import ResponseNotFinite, calibrate
    from pipeline.physics import paper
    from pipeline.physics.model_file import load_model_version
    from pipeline.signal.passage import PassageRecord

    (tmp_path / "nan_fx.py").write_text(NAN_EFFECT.format(cls="NanFit", name="nan_fit_fx"))
    version = load_model_version(
        _model(tmp_path, 'plugins = ["nan_fx.py"]\n[effects.nan_fit_fx]\ngain = { fit = true }\n')
    )
    model = version.build(paper.paper_case())
    t = np.arange(0.0, 3.0, 2e-3)
    w = -1e-3 * np.exp(-(((t - 1.5) / 0.4) ** 2))
    record = PassageRecord(t, w, 0 * t, 500.0, 0, slice(0, 100), 1e-5, paper.MIDSPAN_M)
    assert ResponseNotFinite in BAD_INPUT  # the command line exits 2 with the message
    with pytest.raises(ResponseNotFinite, match=r"effect\(s\) \['nan_fit_fx'\] \(user code\)"):
        calibrate(model, record, identify=False, richardson=False)


@pytest.mark.parametrize("where", ["parent", "absolute", "link"])
def test_a_plugin_outside_the_model_folder_is_refused_and_not_run(tmp_path, capsys, where):
    models, elsewhere = tmp_path / "models", tmp_path / "elsewhere"
    models.mkdir()
    elsewhere.mkdir()
    module = elsewhere / "x.py"
    module.write_text(MARKER)
    rel = {"parent": "../elsewhere/x.py", "absolute": str(module), "link": "x.py"}[where]
    if where == "link":
        (models / "x.py").symlink_to(module)
    path = _model(models, f"plugins = [{rel!r}]\n".replace("'", '"'))
    _refused(capsys, ["model", "check", path], "is outside the model file's folder")
    assert not module.with_suffix(".ran").exists()


def test_a_plugin_beside_the_model_file_runs(tmp_path, capsys):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "ok.py").write_text(MARKER)
    path = _model(tmp_path, 'plugins = ["sub/ok.py"]\n')
    code, _, err = run(capsys, "model", "check", path)
    assert code == 0, err
    assert (tmp_path / "sub" / "ok.ran").exists()


# --- a corpus of bad campaigns (tests/support/bad_campaigns.py): each refused, the store untouched

CORPUS = corpus(TINY)


_GOOD_STORE: dict[str, Path] = {}


@pytest.fixture
def good_store(tiny_campaign, tmp_path_factory, capsys) -> Path:
    """A store holding the tiny campaign (ingested once, copied per test)."""
    if "store" not in _GOOD_STORE:
        store = tmp_path_factory.mktemp("good") / "store"
        assert run(capsys, "ingest", tiny_campaign, "--store", store)[0] == 0
        _GOOD_STORE["store"] = store
    copy = tiny_campaign.parent / "store"
    shutil.copytree(_GOOD_STORE["store"], copy, symlinks=True)
    return copy


@pytest.mark.parametrize("case", sorted(CORPUS))
def test_a_bad_campaign_is_refused_and_the_store_keeps_its_version(
    tiny_campaign, good_store, capsys, case
):
    before = snapshot(good_store)
    breaks, names = CORPUS[case]
    breaks(tiny_campaign)
    _refused(capsys, ["ingest", tiny_campaign, "--store", good_store], names, good_store, before)


SAMPLE_CORPUS = corpus(SAMPLE)


@pytest.fixture(scope="module")
def sample_store(tmp_path_factory) -> Path:
    """A store holding the sample campaign (../shared/data), ingested once."""
    if not (SHARED_DATA / "sample-campaign").is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA}")
    store = tmp_path_factory.mktemp("sample") / "store"
    assert main(["ingest", str(SHARED_DATA / "sample-campaign"), "--store", str(store)]) == 0
    return store


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(SAMPLE_CORPUS))
def test_a_broken_sample_campaign_is_refused_and_the_store_keeps_its_version(
    sample_store, tmp_path, capsys, case
):
    folder = tmp_path / "sample-campaign"
    shutil.copytree(SHARED_DATA / "sample-campaign", folder)
    for p in [folder, *folder.rglob("*")]:
        p.chmod(0o755 if p.is_dir() else 0o644)  # the shared copy is read-only
    store = tmp_path / "store"
    shutil.copytree(sample_store, store, symlinks=True)
    before = snapshot(store)
    breaks, names = SAMPLE_CORPUS[case]
    breaks(folder)
    _refused(capsys, ["ingest", folder, "--store", store], names, store, before)
