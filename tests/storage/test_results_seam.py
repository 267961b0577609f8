"""Issue 26, the results seam: no production module writes a latest-row query, a provenance
dict or a temporary-file write of its own; they go through storage/rows.py and
storage/files.py (docs/design.md, "The results seam"). Each pattern is also shown to catch
the hand-written form it stands for, so the grep cannot pass by matching nothing."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("pipeline", "stages", "storage", "flows", "ballast")
SEAM = {"storage/rows.py", "storage/files.py"}

#: what a module outside the seam must not write, with an example of each that must match
PATTERNS = {
    "latest-row query": (
        re.compile(r"""(max|min|sorted)\(.*\[["']created_at["']\]|\.sort\(.*created_at"""),
        'last = max(rows, key=lambda r: r["created_at"])',
    ),
    "hand-written table read": (
        re.compile(r"""\.read\(["'][a-z_]+["']\)\.to_pylist\(\)"""),
        'rows = [r for r in store.read("modes").to_pylist() if r["campaign"] == c]',
    ),
    "provenance dict": (
        re.compile(r"""["']code_version["']\s*:|["']created_at["']\s*:\s*(datetime|\[)"""),
        '{"run_id": run_id, "code_version": code_version(), "created_at": datetime.now(UTC)}',
    ),
    "temporary-file write": (
        re.compile(r"""\.tmp\b|with_name\(f?["']\.|os\.(replace|rename)\("""),
        'tmp = path.with_name(f".{path.name}.tmp")',
    ),
}

#: known exceptions: (file, pattern name) -> (lines, why); one more line there fails too
ALLOWED = {
    ("pipeline/report/figures.py", "temporary-file write"): (
        1,
        "the figures' own writer: pipeline/ may not import storage/ (docs/design.md, Layers)",
    ),
    ("pipeline/report/figures.py", "latest-row query"): (
        1,
        "the ledger figure orders the rows it is handed; it reads no store",
    ),
    ("stages/monitor.py", "hand-written table read"): (
        2,
        "the campaigns of a structure from the runs table (issue 26: left to the monitor)",
    ),
}


def production_lines():
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel in SEAM:
                continue
            for n, line in enumerate(path.read_text().splitlines(), 1):
                yield rel, n, line


@pytest.mark.parametrize("name", sorted(PATTERNS))
def test_each_pattern_catches_what_it_stands_for(name):
    pattern, example = PATTERNS[name]
    assert pattern.search(example)


def matches() -> dict[tuple[str, str], list[str]]:
    """Every line outside the seam that a pattern matches, by file and pattern name."""
    out: dict[tuple[str, str], list[str]] = {}
    for rel, n, line in production_lines():
        for name, (pattern, _) in PATTERNS.items():
            if pattern.search(line):
                out.setdefault((rel, name), []).append(f"{rel}:{n}: {name}: {line.strip()}")
    return out


def test_no_latest_query_provenance_or_temporary_write_outside_the_seam():
    found = [
        line
        for where, lines in matches().items()
        if len(lines) > ALLOWED.get(where, (0, ""))[0]
        for line in lines
    ]
    assert not found, "\n".join(found)


def test_every_allowed_exception_is_still_there():
    """An exception that went away leaves ``ALLOWED`` (its count falls), so none hides a new
    one."""
    seen = {where: len(lines) for where, lines in matches().items()}
    gone = {w: n for w, (n, _) in ALLOWED.items() if seen.get(w, 0) < n}
    assert not gone, gone


def _ledger(store, *, passage: str, version: str, error: float, at: int) -> None:
    from datetime import UTC, datetime

    from storage.rows import Provenance, result_table

    prov = Provenance(
        campaign="c",
        input_hash="h",
        run_id="r",
        passage=passage,
        model_version=version,
        created_at=datetime(2024, 1, 1, 0, 0, at, tzinfo=UTC),
    )
    row = {"model_name": version, "parent": None, "error": error, "correlation": 0.9}
    store.merge("ledger", result_table("ledger", [row], prov))


def test_latest_latest_run_and_latest_per_read_one_rule(tmp_path):
    from storage.delta import Store
    from storage.rows import latest, latest_per, latest_run

    store = Store(tmp_path)
    assert latest(store, "ledger", "c") is None and latest_run(store, "ledger", "c") == []
    _ledger(store, passage="P1", version="v1", error=0.3, at=1)
    _ledger(store, passage="P1", version="v2", error=0.2, at=3)
    _ledger(store, passage="P2", version="v1", error=0.1, at=2)
    assert latest(store, "ledger", "c")["error"] == 0.2
    assert latest(store, "ledger", "c", model_version="v1")["error"] == 0.1
    assert latest(store, "ledger", "other") is None
    run = latest_run(store, "ledger", "c", same=("model_version",))
    assert [r["error"] for r in run] == [0.2]
    per = latest_per(store, "ledger", "c", "passage")
    assert {k: r["error"] for k, r in per.items()} == {("P1",): 0.2, ("P2",): 0.1}


def test_provenance_fills_run_code_version_and_time():
    from storage.delta import code_version
    from storage.rows import Provenance, result_table

    prov = Provenance.of(campaign="c", input_hash="h", run_id=None)
    assert len(prov.run_id) == 12 and prov.code_version == code_version()
    t = result_table("qa", [{"check": "x", "severity": "info"}], prov)
    row = t.to_pylist()[0]
    assert row["campaign"] == "c" and row["passage"] is None and row["check"] == "x"


def test_figure_paths_follow_one_rule(tmp_path):
    from storage.delta import Store
    from storage.files import figure_path

    store = Store(tmp_path)
    folder = store.files_root / "figures" / "c"
    assert figure_path(store, "c", "ledger") == folder / "ledger.png"
    got = figure_path(store, "c", "sobol", passage="P1", model_version="0123456789abcdef")
    assert got == folder / "P1-0123456789ab-sobol.png"


def test_a_killed_writers_temporary_goes_with_the_next_write(tmp_path):
    from storage.files import write_text_via_temporary, write_via_temporary

    stale = tmp_path / ".out.txt.999999999-1.tmp"  # no such process
    stale.write_text("partial")
    alive = tmp_path / f".out.txt.{os.getpid()}-0.tmp"  # a writer still running
    alive.write_text("partial")
    write_text_via_temporary(tmp_path / "out.txt", "whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == [alive.name, "out.txt"]
    alive.unlink()

    def folder(tmp):
        tmp.mkdir()
        (tmp / "a").write_text("x")

    write_via_temporary(tmp_path / "folder", folder)  # a new folder, whole or not at all
    assert (tmp_path / "folder" / "a").read_text() == "x"
    with pytest.raises(OSError):
        write_via_temporary(tmp_path / "folder", folder)  # not over a folder with content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "out.txt"]
