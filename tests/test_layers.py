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


def test_no_import_cycle_in_pipeline():
    """Module-level imports inside pipeline/ form no cycle (function-level ones are not needed
    to break any)."""
    graph = {}
    for path in sorted((REPO / "pipeline").rglob("*.py")):
        mod = ".".join(path.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")
        tree = ast.parse(path.read_text(), str(path))
        deps = set()
        for node in tree.body:  # module level only
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                deps.add(node.module)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        # a package importing its own submodules (``from pkg import sub``) is no cycle
        graph[mod] = {d for d in deps if d.startswith("pipeline.") and d != mod}
    cycles = []

    def visit(mod, stack):
        for dep in graph.get(mod, ()):
            if dep in stack:
                cycles.append([*stack[stack.index(dep) :], dep])
            elif dep not in done:
                visit(dep, [*stack, dep])
        done.add(mod)

    done: set[str] = set()
    for mod in graph:
        if mod not in done:
            visit(mod, [mod])
    assert not cycles, cycles


def test_no_flow_module_shadows_a_top_level_package():
    """Prefect loads a deployment's entrypoint with its folder on sys.path: a module in flows/
    named like a top-level package would shadow it in every deployed run."""
    tops = {p.parent.name for p in REPO.glob("*/__init__.py")}
    shadows = sorted(p.stem for p in (REPO / "flows").glob("*.py") if p.stem in tops)
    assert not shadows, shadows
