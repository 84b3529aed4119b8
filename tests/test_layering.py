"""The layering rules of docs/architecture.md, read from the source (ast), not by importing it,
function-level imports included: ``planner/`` never imports the web layer (ruff's TID251
says the same in pyproject.toml) and no import circle joins two modules of ``planner/`` (nor
of ``api/``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLANNER = ROOT / "planner"


def module_name(path: Path, base: Path = ROOT) -> str:
    parts = list(path.relative_to(base).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_names(tree: ast.AST, package: str) -> set[str]:
    """Every module an ``import`` anywhere in ``tree`` names (function bodies included): for
    ``from a import b`` both ``a`` and ``a.b`` (b may be a module); relative imports resolved
    against ``package``."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def import_graph(root: Path = PLANNER) -> dict[str, set[str]]:
    """Module -> the modules of ``root``'s package it imports (packages' ``__init__`` only when
    named themselves)."""
    paths = {module_name(p, root.parent): p for p in sorted(root.rglob("*.py"))}
    graph = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = imported_names(ast.parse(path.read_text(encoding="utf-8")), package)
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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


WEB = ("api", "fastapi", "starlette", "uvicorn", "nicegui", "pydantic")
"""The web layer and its stack: what ``planner/`` never imports."""


@pytest.mark.parametrize("path", sorted(PLANNER.rglob("*.py")), ids=lambda p: module_name(p))
def test_planner_never_imports_the_web_layer(path):
    found = imported_names(ast.parse(path.read_text(encoding="utf-8")), module_name(path))
    bad = sorted(name for name in found if name.split(".")[0] in WEB)
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_the_web_check_sees_imports_anywhere():
    """The check is not vacuous: imports under if/try and in function bodies count."""
    tree = ast.parse(
        "import os\ntry:\n    import api.app\nexcept ImportError:\n    pass\n"
        "def f():\n    from fastapi import FastAPI\n    import nicegui.ui\n"
    )
    found = imported_names(tree, "planner")
    assert {"api.app", "fastapi", "nicegui.ui"} <= found
    assert sorted(n for n in found if n.split(".")[0] in WEB) == [
        "api.app", "fastapi", "fastapi.FastAPI", "nicegui.ui"
    ]  # fmt: skip


def test_no_import_circle_between_planner_modules():
    circles = cycles(import_graph())
    assert not circles, f"import circles in planner/ (function-level imports count): {circles}"


def test_no_import_circle_between_api_modules():
    circles = cycles(import_graph(ROOT / "api"))
    assert not circles, f"import circles in api/ (function-level imports count): {circles}"


def test_the_circle_check_sees_function_level_and_relative_imports(tmp_path):
    """The check is not vacuous: a circle closed by an import inside a function, or by a
    relative import, is found."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from .. import c\n")
    (pkg / "c.py").write_text("import pkg.a\n")
    (pkg / "d.py").write_text("from pkg import a\n")
    assert cycles(import_graph(pkg)) == [["pkg.a", "pkg.c", "pkg.sub.b"]]


MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 60
"""docs/architecture.md's sizes: a module of one concept, a function that reads as its steps
(its body after the docstring)."""


def function_lengths(tree: ast.AST) -> dict[str, int]:
    """Each function's body length in lines, its docstring left out, by name and line."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            first = node.body[0]
            documented = isinstance(first, ast.Expr) and isinstance(
                getattr(first, "value", None), ast.Constant
            ) and isinstance(first.value.value, str)  # fmt: skip
            start = first.end_lineno + 1 if documented else node.lineno
            out[f"{node.name}:{node.lineno}"] = node.end_lineno - start + 1
    return out


@pytest.mark.parametrize("package", ["planner", "api"])
def test_modules_and_functions_stay_small(package):
    long_modules, long_functions = [], []
    for path in sorted((ROOT / package).rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > MAX_MODULE_LINES:
            long_modules.append(f"{path.relative_to(ROOT)} ({text.count(chr(10))} lines)")
        for name, length in function_lengths(ast.parse(text)).items():
            if length > MAX_FUNCTION_LINES:
                long_functions.append(f"{path.relative_to(ROOT)} {name} ({length} lines)")
    assert not long_modules, long_modules
    assert not long_functions, long_functions


def test_the_size_check_measures_bodies_without_docstrings():
    source = 'def f():\n    """doc\n\n    more"""\n    a = 1\n    return a\n\ndef g(): pass\n'
    assert function_lengths(ast.parse(source)) == {"f:1": 2, "g:8": 1}
