"""The package's layout is its data flow (docs/conventions.md, "The package's layout").

Every import of ``meii_model`` (function-level ones included) goes from a stage to itself or
to an earlier stage, and no module imports itself back through others. The public API of
``meii_model/__init__.py`` and the paths the README names resolve.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

import meii_model
from tests.conftest import REPO

PACKAGE = REPO / "meii_model"
#: The stages in their order: a module may import its own stage and those before it.
STAGES = ("errors", "files", "params", "kinematics", "robot", "dynamics", "writers", "engines",
          "validate", "commands")  # fmt: skip
#: Static files a writer copies into a build: data, not modules of the library.
DATA_FOLDERS = ("package_files",)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def library_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))
            if not any(folder in p.parts for folder in DATA_FOLDERS)}  # fmt: skip


def imported_modules(name: str, path: Path, modules) -> set[str]:
    """The library modules ``name`` imports anywhere in its file. ``from pkg import sub``
    is an import of ``pkg.sub`` (Python runs ``pkg/__init__`` first either way, which is
    the package's own business, not an arrow between modules)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text("utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                kept = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*kept, *([node.module] if node.module else [])])
            subs = [f"{base}.{alias.name}" for alias in node.names]
            targets = [s for s in subs if s in modules]
            if len(targets) < len(subs):
                targets.append(base)
        else:
            continue
        found.update(t for t in targets if t in modules and t != name)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = library_modules()
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def stage(name: str) -> int | None:
    parts = name.split(".")
    return STAGES.index(parts[1]) if len(parts) > 1 and parts[1] in STAGES else None


def arrows_up(graph) -> list[str]:
    return [f"{a} (stage {STAGES[stage(a)]}) imports {b} (stage {STAGES[stage(b)]})"
            for a, targets in sorted(graph.items()) for b in sorted(targets)
            if stage(a) is not None and stage(b) is not None and stage(b) > stage(a)]  # fmt: skip


def circles(graph) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_goes_from_a_stage_to_a_later_one():
    assert arrows_up(import_graph()) == []


def test_no_module_imports_itself_back():
    assert circles(import_graph()) == []


def test_the_walk_sees_function_level_imports_and_circles():
    """The checks above can fail: on a made-up graph, and on a function-level import."""
    a, b = "meii_model.robot.a", "meii_model.writers.b"
    graph = {a: {b}, b: {a}}
    assert circles(graph) == [[a, b]]
    assert arrows_up(graph) == ["meii_model.robot.a (stage robot) imports meii_model.writers.b "
                                "(stage writers)"]  # fmt: skip
    modules = library_modules()
    nested = PACKAGE / "writers" / "manifest.py"
    assert "meii_model.robot.model" in imported_modules("meii_model.writers.manifest", nested,
                                                        modules)  # fmt: skip
    inside = imported_modules("meii_model.engines.opensim_analysis",
                              PACKAGE / "engines" / "opensim_analysis.py", modules)  # fmt: skip
    assert "meii_model.writers.osim" in inside  # imported inside a function


def test_the_top_level_is_the_stages():
    entries = sorted(p.name for p in PACKAGE.iterdir() if p.name != "__pycache__")
    assert entries == sorted(["__init__.py", *(f"{s}.py" if (PACKAGE / f"{s}.py").exists() else s
                                               for s in STAGES)])  # fmt: skip


@pytest.mark.parametrize("name", sorted(n for n, p in library_modules().items()
                                        if p.name == "__init__.py" and n != "meii_model"))
def test_every_package_says_what_it_holds_and_may_import(name):
    doc = ast.get_docstring(ast.parse(library_modules()[name].read_text("utf-8")))
    assert doc and len(doc.splitlines()[0]) > 10, f"{name}: no docstring"
    if name.count(".") == 1 or name.startswith("meii_model.commands."):
        assert re.search(r"\bmay import\b", doc, re.IGNORECASE), f"{name}: no 'May import'"


def test_the_public_api_resolves():
    assert meii_model.__all__[0] == "__version__"
    for name in meii_model.__all__:
        assert getattr(meii_model, name) is not None
    solution = meii_model.solve_rps([0.0, 0.0, 0.095])
    assert solution.ok and list(solution.statuses) == [meii_model.Status.OK]
    back = meii_model.rps_from_serial(meii_model.serial_from_rps(solution.q))
    assert abs(back - solution.q).max() < 1e-12
    with pytest.raises(AttributeError):
        meii_model.not_a_name  # noqa: B018


def test_every_module_path_the_readme_and_docs_name_imports():
    paths = set()
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        paths.update(re.findall(r"`(meii_model(?:\.[a-z_0-9]+)+)", doc.read_text("utf-8")))
    assert paths
    for path in sorted(paths):
        module, _, attribute = path, "", ""
        while module:
            try:
                imported = importlib.import_module(module)
                break
            except ModuleNotFoundError:
                module, _, last = module.rpartition(".")
                attribute = f"{last}.{attribute}".strip(".")
        for part in filter(None, attribute.split(".")):
            assert hasattr(imported, part), f"{path}: {module} has no {part!r}"
            imported = getattr(imported, part)
