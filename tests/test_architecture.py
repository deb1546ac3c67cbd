"""The package's shape: no import cycle, modules of one concept and a bounded size.

The imports are read from the source (every ``import`` and ``from ... import``,
inside functions too), except those under ``if TYPE_CHECKING:``, which never run.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "elbowroom"
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(SRC.rglob("*.py")):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``name`` imports at run time."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child.test):
                for other in child.orelse:
                    visit(other)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names if a.name in known)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    head = package.split(".")[: len(package.split(".")) - (child.level - 1)]
                    base = ".".join([*head, base] if base else head)
                for a in child.names:
                    sub = f"{base}.{a.name}"
                    if sub in known:
                        found.add(sub)
                    elif base in known:
                        found.add(base)
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    found.discard(name)
    return found


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, set(mods)) for name, path in mods.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return out


def test_the_graph_reader_sees_imports_and_cycles() -> None:
    graph = import_graph()
    assert "elbowroom.errors" in graph["elbowroom.scenario.load"]
    assert "elbowroom.scenario.build" in graph["elbowroom.scenario.load"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle() -> None:
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_the_bottom_modules_import_nothing_above_them() -> None:
    graph = import_graph()
    for bottom in ("elbowroom.errors", "elbowroom.jit", "elbowroom.scenarios"):
        if bottom in graph:
            assert graph[bottom] <= {"elbowroom.errors"}, (bottom, graph[bottom])
    robot = {m for m in graph if m.startswith("elbowroom.robot")}
    for m in robot:
        up = {d for d in graph[m] if d.startswith(("elbowroom.scene", "elbowroom.control"))}
        assert not up, f"{m} imports upward: {sorted(up)}"


def test_every_module_states_its_concept_and_stays_small() -> None:
    long = {}
    for name, path in _modules().items():
        text = path.read_text(encoding="utf-8")
        assert ast.get_docstring(ast.parse(text)), f"{name} has no module docstring"
        lines = text.count("\n")
        if lines > MAX_LINES:
            long[name] = lines
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def _layers() -> dict[str, int]:
    """``{package: layer}`` from the table in ``docs/architecture.md``."""
    import re

    doc = (SRC.parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = doc.split("<!-- layers:", 1)[1].split("```text", 1)[1].split("```", 1)[0]
    out = {}
    for line in block.strip().splitlines():
        match = re.match(r"^(\d+)\s+((?:[a-z_]+ )*[a-z_]+)\s{2,}", line)
        assert match, line
        for name in match.group(2).split():
            out[name] = int(match.group(1))
    return out


def _package(module: str) -> str:
    return module.split(".")[1] if "." in module else ""


def test_every_import_goes_down_the_layers_of_docs_architecture() -> None:
    layers = _layers()
    graph = import_graph()
    packages = {_package(m) for m in graph} - {""}
    assert packages == set(layers), "docs/architecture.md's table and src/ differ"
    wrong = []
    for a, deps in graph.items():
        if a == "elbowroom":
            continue  # the facade re-exports from everywhere
        assert "elbowroom" not in deps, f"{a} imports the package facade"
        for b in deps:
            pa, pb = _package(a), _package(b)
            if pa != pb and layers[pa] <= layers[pb]:
                wrong.append(f"{a} -> {b}")
    assert not wrong, "imports that go up or sideways: " + ", ".join(sorted(wrong))


def test_the_version_is_the_projects() -> None:
    import tomllib

    from elbowroom.version import __version__

    project = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())["project"]
    assert __version__ == project["version"]


@pytest.mark.parametrize("package", ["elbowroom", "elbowroom.sim", "elbowroom.live"])
def test_lazy_packages_list_each_name_once_and_every_name_imports(package: str) -> None:
    """A package whose names are imported on first use lists them three times: under
    ``TYPE_CHECKING`` and in ``__all__`` for static tools, in ``_HOME`` for the import.
    ``__all__`` and ``_HOME`` agree, and every name comes from the module it names."""
    import importlib

    module = importlib.import_module(package)
    homes = module._HOME
    assert set(module.__all__) - {"__version__"} == set(homes)
    for name, home in homes.items():
        assert getattr(module, name) is getattr(importlib.import_module(home), name), name
