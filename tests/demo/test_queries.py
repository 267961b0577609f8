"""docs/queries.md runs: every ``python`` block, in order in one namespace, against the demo's
store (the page's ``ballast-demo/store`` replaced by the test's); each block after the first
leaves a non-empty table in ``df``."""

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "queries.md"


def blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_every_query_on_the_page_runs_against_the_demo_store(small_demo, capsys):
    found = blocks()
    assert len(found) >= 8
    ns: dict = {}
    for i, code in enumerate(found):
        ns.pop("df", None)
        exec(
            compile(
                code.replace("ballast-demo/store", str(small_demo.store)), f"block {i}", "exec"
            ),
            ns,
        )
        if i:
            assert "df" in ns, f"block {i} leaves no df"
            assert len(ns["df"]) > 0, f"block {i} found nothing:\n{code}"
    out = capsys.readouterr().out
    for step in small_demo.summary["passages"][0]["steps"]:
        assert step["model_version"] in out
