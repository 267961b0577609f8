"""The layers of docs/design.md hold: every import of every module, read from its source
(function-level imports included), stays within what its layer may import."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: layer -> top-level packages it must not import
FORBIDDEN = {
    "pipeline": {"prefect", "prefect_dask", "storage", "stages", "ballast", "flows"},
    "schemas": {"prefect", "storage", "stages", "ballast", "flows"},
    "storage": {"prefect", "prefect_dask", "stages", "ballast", "flows"},
    "stages": {"prefect", "prefect_dask", "ballast", "flows"},
}
#: what storage/ may take from pipeline/: the records it stores, no use cases
STORAGE_MAY_IMPORT = {"pipeline.ingest.campaign", "pipeline.ingest.records"}


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_each_layer_imports_only_what_it_may(layer):
    bad = []
    for path in sorted((REPO / layer).rglob("*.py")):
        for name in imports(path):
            top = name.split(".")[0]
            if top in FORBIDDEN[layer]:
                bad.append(f"{path.relative_to(REPO)}: {name}")
            if layer == "storage" and top == "pipeline" and name not in STORAGE_MAY_IMPORT:
                bad.append(f"{path.relative_to(REPO)}: {name} (a use case in storage/)")
    assert not bad, bad
