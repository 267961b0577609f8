"""Issue 25: outputs that used to fail after a commit, or leave a file behind.

- ``figures/`` read-only: ``oma`` refuses before its first commit (``modes`` and ``poles`` were
  committed, then the figure failed), naming the folder; a read-only ``figures/<campaign>``
  is found by the stage itself (the flows call it too);
- ``--out`` that is a folder: refused where it is parsed, naming the option, and a write that
  fails removes its temporary file (a 624 KB ``.NAME.tmp`` was left behind).

The read-only folders are mounted read-only tmpfs (root writes through a mode of 0o555); the
tests skip where mounting is not permitted.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from stages.errors import StageInputError
from stages.modes import identify
from storage.delta import TABLES, Store
from storage.files import write_text_via_temporary
from tests.support.cli import run_ballast


def versions(store_dir: Path) -> dict[str, int | None]:
    """Every table's Delta version (``None``: never written)."""
    store = Store(store_dir)
    return {t: store.version(t) for t in TABLES}


@pytest.fixture
def store(tiny_campaign, tmp_path) -> Path:
    """A store holding the tiny campaign."""
    r = run_ballast("ingest", str(tiny_campaign), "--store", str(tmp_path / "store"))
    assert r.returncode == 0, r.stderr
    return tmp_path / "store"


@pytest.fixture
def read_only(tmp_path):
    """A function mounting an empty read-only tmpfs at a folder (unmounted at teardown)."""
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    mounted: list[Path] = []

    def mount(folder: Path) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        cmd = ["mount", "-t", "tmpfs", "-o", "size=1m,ro", "tmpfs", str(folder)]
        if subprocess.run(cmd, check=False, capture_output=True).returncode != 0:
            pytest.skip("mounting a tmpfs is not permitted here")
        mounted.append(folder)
        return folder

    yield mount
    for folder in reversed(mounted):
        subprocess.run(["umount", "-l", str(folder)], check=False)


def _refused(r, *named: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for text in named:
        assert text in r.stderr, (text, r.stderr)


def test_oma_with_a_read_only_figures_folder_commits_nothing(store, read_only):
    figures = read_only(store / "figures")
    before = versions(store)
    r = run_ballast("oma", "tiny", "--store", str(store))
    _refused(r, f"{figures} is read-only", "nothing was computed or written")
    assert "keeps its last complete version" not in r.stderr  # nothing was committed at all
    assert versions(store) == before
    assert before["modes"] is None and before["poles"] is None


def test_oma_with_a_read_only_campaign_figure_folder_commits_nothing(store, read_only):
    folder = read_only(store / "figures" / "tiny")
    before = versions(store)
    r = run_ballast("oma", "tiny", "--store", str(store))
    _refused(r, f"figure folder {folder}: read-only file system", "nothing was computed")
    assert versions(store) == before


def test_the_stage_checks_the_figure_folder_before_identifying(store, read_only):
    read_only(store / "figures" / "tiny")
    before = versions(store)
    with pytest.raises(StageInputError, match=r"figure folder .*tiny: read-only file system"):
        identify(Store(store), "tiny")
    assert versions(store) == before


@pytest.mark.parametrize("command", ["report", "simulate", "model add"])
def test_an_out_that_is_a_folder_is_refused_naming_the_option(store, tmp_path, command):
    folder = tmp_path / "out"
    folder.mkdir()
    model = tmp_path / "m.toml"
    model.write_text('name = "base"\n')
    argv = {
        "report": ["report", "tiny", "--store", str(store)],
        "simulate": ["simulate", "tiny", "--passage", "P1", "--model", str(model)],
        "model add": ["model", "add", str(model), "bridge_damping"],
    }[command]
    if command == "simulate":
        argv += ["--store", str(store)]
    before = versions(store)
    r = run_ballast(*argv, "--out", str(folder))
    _refused(r, f"argument --out: {folder} is a folder; give the file to write")
    assert r.stdout == ""
    assert list(tmp_path.glob(".*tmp*")) == [] and list(folder.iterdir()) == []
    assert versions(store) == before


def test_a_write_that_fails_leaves_no_temporary_file(tmp_path):
    folder = tmp_path / "report.html"
    folder.mkdir()  # a folder where the file goes: the rename over it fails
    with pytest.raises(IsADirectoryError):
        write_text_via_temporary(folder, "x" * 624_000)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]
    out = write_text_via_temporary(tmp_path / "ok.html", "<p>whole</p>")
    assert out.read_text() == "<p>whole</p>"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.html", "report.html"]
