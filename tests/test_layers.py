"""The package's own imports: no cycles, and no import from a lower layer to a higher one.

Read from the source with :mod:`ast` (every ``import`` and ``from ... import``, at module
level, inside functions and under ``TYPE_CHECKING`` alike: an import inside a function to
dodge a cycle is still a dependency). The layers follow the data flow of DESIGN.md §2:

    errors, atomic, runlock, executors, heap → geometry → core (Clip, Skeleton) → io, kinematics →
    observations → model → predictions, calibration, paper, presentation → viz → training, convert,
    manifest →
    cli, cli_predict, cli_fill, cli_names, rerun_loader

A module may import its own layer and the layers below it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mocap_gpdm"

LAYERS = [
    {"errors", "atomic", "runlock", "executors", "heap"},
    {"geometry"},
    {"core"},
    {"io", "kinematics"},
    {"observations"},
    {"model"},
    {"predictions", "calibration", "paper", "presentation"},
    {"viz"},
    {"training", "convert", "manifest"},
    {"cli", "cli_predict", "cli_fill", "cli_names", "rerun_loader"},
]
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """The mocap_gpdm modules that ``path`` imports, as dotted names."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "mocap_gpdm"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "mocap_gpdm":
                continue
            found.add(target)
            for alias in node.names:  # `from . import x` may import the submodule x
                candidate = f"{target}.{alias.name}"
                if (PACKAGE.parent / Path(*candidate.split("."))).with_suffix(".py").exists() or (
                    PACKAGE.parent / Path(*candidate.split(".")) / "__init__.py"
                ).exists():
                    found.add(candidate)
    return found


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    return LAYER.get(parts[1]) if len(parts) > 1 else None


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return {module_name(p): imports_of(p) - {module_name(p)} for p in sorted(PACKAGE.rglob("*.py"))}


def test_every_module_has_a_layer(graph):
    unplaced = sorted(m for m in graph if m != "mocap_gpdm" and layer_of(m) is None)
    assert not unplaced, f"modules outside the layer map {unplaced}: add them to LAYERS (and DESIGN.md's picture)"


def test_no_import_goes_up_a_layer(graph):
    upward = sorted(
        (m, t)
        for m, targets in graph.items()
        for t in targets
        if layer_of(m) is not None and layer_of(t) is not None and layer_of(t) > layer_of(m)
    )
    assert not upward, "imports from a lower layer to a higher one:\n" + "\n".join(f"{m} -> {t}" for m, t in upward)


def _is_package(module: str) -> bool:
    return (PACKAGE.parent / Path(*module.split(".")) / "__init__.py").exists()


def test_no_import_cycles(graph):
    """Between modules, a package's ``__init__`` excepted as a target of its own submodules' imports."""
    edges = {
        m: {t for t in targets if t in graph and not (_is_package(t) and m.startswith(t + "."))}
        for m, targets in graph.items()
    }
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_checker_sees_what_it_must(tmp_path):
    """The parser resolves relative, absolute and function-level imports (so the tests above can fail)."""
    sample = PACKAGE / "viz" / "recording.py"
    found = imports_of(sample)
    assert "mocap_gpdm.atomic" in found and any(t.startswith("mocap_gpdm.viz.") for t in found)
    assert layer_of("mocap_gpdm.cli") > layer_of("mocap_gpdm.training") > layer_of("mocap_gpdm.viz")
    assert layer_of("mocap_gpdm.kinematics") == layer_of("mocap_gpdm.io") > layer_of("mocap_gpdm.core")
