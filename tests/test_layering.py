"""The package's layering: no module imports one from a layer above its own.

The layers, top to bottom: the command line; many tasks, sweeps and comparisons;
the baselines; result files, figures and certification; verification; the executor and the
planner; preimages; tasks; loaders; the kinematic model; the collision world;
the basics. Function-level (lazy) imports count too. Within a layer, no modules import
each other in a circle (lazy and ``TYPE_CHECKING`` imports count there too).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "ftp"

LAYERS: list[set[str]] = [
    {"cli"},
    {"study"},
    {"pipeline"},
    {"baselines"},
    {"results", "viz", "certification"},
    {"execution.verification"},
    {"execution.after_failure"},
    {
        "execution.control",
        "execution.controller",
        "execution.dense",
        "execution.events",
        "execution.velocity",
        "execution.maxima",
        "execution.acceleration",
        "execution.limits",
        "execution.recovery",
        "planner",
    },
    {"preimage"},
    {"task"},
    {"model.task_robot"},
    {"model.loaders", "model.catalog"},
    {"model.expansion", "model.example"},
    {"model.xacro_safe", "model.self_collision", "model.dh", "model.places", "model.native"},
    {"model.robot"},
    {"model.collision", "model.arm"},
    {
        "model.kinematics",
        "model.continuous",
        "model.obstacles",
        "model.reach",
        "execution.resolution",
    },
    {
        "bounded",
        "io",
        "linalg",
        "path",
        "progress",
        "settings",
        "tables",
        "model.task_space",
        "model.urdf_check",
        "angles",
    },
    {"kernels"},
    {"exceptions"},
    {"model", "execution"},  # the folders' own __init__: a docstring, no imports
]


def layer_of(module: str) -> int:
    """The layer of ``module`` (e.g. ``model.loaders``): its longest entry in LAYERS."""
    parts = module.split(".")
    for length in range(len(parts), 0, -1):
        prefix = ".".join(parts[:length])
        for index, layer in enumerate(LAYERS):
            if prefix in layer:
                return index
    raise AssertionError(f"ftp.{module} is in no layer: add it to LAYERS")


def module_of(path: Path) -> str:
    """``ftp/planner/sweep.py`` -> ``planner.sweep``; a package's ``__init__`` -> its name."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(source: str, module: str, is_package: bool = False) -> set[str]:
    """The ftp modules some source imports (relative to the package, e.g. ``planner.sweep``).

    Args:
        source: Python source text.
        module: Its module, relative to the package (``planner.sweep``).
        is_package: Whether it is a package's ``__init__``.
    """
    parts = module.split(".") if module else []
    package = parts if is_package else parts[:-1]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
                if target:
                    found.add(target)
                else:  # ``from . import x`` at the top of the package
                    found |= {a.name for a in node.names}
            elif node.module and node.module.startswith("ftp."):
                found.add(node.module.removeprefix("ftp."))
        elif isinstance(node, ast.Import):
            found |= {a.name.removeprefix("ftp.") for a in node.names if a.name.startswith("ftp.")}
    return found


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """Imports of ``module`` from a layer above its own."""
    own = layer_of(module)
    return [
        f"ftp.{module} (layer {own}) imports ftp.{target} (layer {layer_of(target)})"
        for target in sorted(imports_of(source, module, is_package))
        if layer_of(target) < own
    ]


FILES = sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE or p.name != "__init__.py")


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_higher_layer(path: Path) -> None:
    is_package = path.name == "__init__.py"
    assert violations(path.read_text(), module_of(path), is_package) == []


def test_the_checker_can_fail() -> None:
    """An upward import is caught, whether relative, absolute or lazy."""
    assert violations("from ..cli import main\n", "planner.sweep")
    assert violations("import ftp.execution.verification\n", "model.robot")
    assert violations("def f():\n    from .batch import run_batch\n", "study.compare") == []
    assert violations("def f():\n    from .viz.figures import plan_figures\n", "task")
    assert violations("from .sweep import StepSets\n", "planner.regions") == []


def import_graph() -> dict[str, set[str]]:
    """Each module of the package -> the package's modules it imports (resolved to files)."""
    modules = {module_of(p): p for p in FILES}
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        targets = set()
        for target in imports_of(path.read_text(), module, path.name == "__init__.py"):
            parts = target.split(".")
            while parts and ".".join(parts) not in modules:
                parts.pop()  # ``planner.graph.Blocking`` -> ``planner.graph``
            if parts and ".".join(parts) != module:
                targets.add(".".join(parts))
        graph[module] = targets
    return graph


def a_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One circle of imports (its modules, the first repeated at the end), or ``[]``."""
    done: set[str] = set()
    for root in sorted(graph):
        stack, trail = [(root, iter(sorted(graph.get(root, ()))))], [root]
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                done.add(node)
                stack.pop()
                trail.pop()
            elif child in trail:
                return [*trail[trail.index(child) :], child]
            elif child not in done:
                stack.append((child, iter(sorted(graph.get(child, ())))))
                trail.append(child)
    return []


def test_no_import_cycle() -> None:
    assert a_cycle(import_graph()) == []


def test_the_cycle_checker_can_fail() -> None:
    """A circle is found, however long and wherever it starts; a diamond is no circle."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"d", "a"}, "d": set()}
    assert a_cycle(graph) == ["a", "b", "c", "a"]
    assert a_cycle({"x": {"y", "z"}, "y": {"w"}, "z": {"w"}, "w": set()}) == []
    assert a_cycle({"p": {"q"}, "q": {"r"}, "r": {"q"}}) == ["q", "r", "q"]
    assert "planner.verdict" in import_graph()["planner.graph"]  # it sees real imports
