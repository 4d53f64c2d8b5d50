"""The package layers of docs/architecture.md, beyond what `lint-imports` checks.

import-linter (contracts in pyproject.toml, run by scripts/test) sees import statements.
It cannot see a module path written as a string (`importlib.import_module("sim_node.x")`,
an entry-point string, `python -m policy_node.node`), and it has no contract for import
cycles between arbitrary modules. These tests close both gaps.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import grimp
import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
BASE = "dsgnav"
PACKAGES = ("dsgnav", "sim_node", "dsg_node", "policy_node", "record_node", "dsgnav_lab")
HIGHER = tuple(p for p in PACKAGES if p != BASE)
# A dotted module path of a higher package: `sim_node.scene`, `dsgnav_lab.cli:main`.
MODULE_PATH = re.compile(r"\b(" + "|".join(HIGHER) + r")(\.[A-Za-z_]\w*)+")
DYNAMIC_IMPORTS = {"import_module", "__import__", "find_spec", "run_module", "entry_points"}
# A dynamic import in the base must say on its line that it imports only packages outside
# ours (msgcheck imports the built ROS message packages to see whether they exist).
EXTERNAL_PRAGMA = "# layers: external only"


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the docstring nodes (prose may name the layers above; code may not)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def upward_strings(source: str) -> list[str]:
    """Problems in one base module: higher module paths in strings, dynamic imports."""
    tree = ast.parse(source)
    lines = source.splitlines()
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            m = MODULE_PATH.search(node.value)
            if m:
                found.append(f"line {node.lineno}: module path {m.group(0)!r} in a string")
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in DYNAMIC_IMPORTS and EXTERNAL_PRAGMA not in lines[node.lineno - 1]:
                found.append(f"line {node.lineno}: dynamic import {name}()")
    return found


def test_the_check_sees_module_paths_and_dynamic_imports() -> None:
    bad = (
        '"""Docs may say sim_node.scene."""\nimport importlib\n'
        'MODS = ("policy_node.cli",)\nimportlib.import_module("x")\n'
        'CMD = f"python -m dsgnav_lab.cli {1}"\n'
        f'importlib.import_module("dsgnav_msgs.msg")  {EXTERNAL_PRAGMA}\n'
    )
    problems = upward_strings(bad)
    assert sorted(p.split(":")[0] for p in problems) == ["line 3", "line 4", "line 5"], problems
    assert upward_strings('TOPIC_OWNER = "sim_node"  # a node name, not a module\n') == []


@pytest.mark.parametrize("path", sorted((SRC / BASE).rglob("*.py")), ids=lambda p: p.name)
def test_base_names_no_higher_module_as_a_string(path: Path) -> None:
    assert upward_strings(path.read_text()) == [], f"{path.relative_to(SRC)}"


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    counter = 0
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.find_modules_directly_imported_by(w)))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_no_import_cycle_between_modules() -> None:
    """Every import counts, also the lazy ones inside functions (a cycle is a cycle);
    imports under `if TYPE_CHECKING:` do not run and are left out."""
    graph = grimp.build_graph(*PACKAGES, cache_dir=None, exclude_type_checking_imports=True)
    assert _cycles(graph) == []


def test_cycle_finder_finds_a_cycle() -> None:
    graph = grimp.ImportGraph()
    for m in ("a", "a.x", "a.y", "a.z"):
        graph.add_module(m)
    graph.add_import(importer="a.x", imported="a.y")
    graph.add_import(importer="a.y", imported="a.x")
    graph.add_import(importer="a.y", imported="a.z")
    assert _cycles(graph) == [["a.x", "a.y"]]


def test_the_architecture_page_names_every_module_of_the_lab() -> None:
    """docs/architecture.md lists what `dsgnav_lab` holds module by module: each of its
    top-level modules and sub-packages appears in that row, so a new one is placed on the
    page when it is written (the page had lost six)."""
    page = (SRC.parent / "docs" / "architecture.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith("| 4 | `dsgnav_lab` |"))
    names = {
        p.stem if p.is_file() else p.name
        for p in (SRC / "dsgnav_lab").iterdir()
        if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()
    }
    assert "experiment" in names and "cli" in names
    missing = sorted(n for n in names if f"`{n}" not in row)
    assert not missing, f"docs/architecture.md's dsgnav_lab row does not name {missing}"
