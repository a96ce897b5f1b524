"""No import circle in src/vsmpc: every import (top-level or inside a function) walked with ``ast``."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def module_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module name → the package's modules it imports (``from a import b`` counts a.b if b is a module)."""
    files = {}
    for path in (root / package).rglob("*.py"):
        parts = path.relative_to(root).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        files[name] = path
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    here = name.split(".") if is_pkg else name.split(".")[:-1]
                    here = here[: len(here) - (node.level - 1)]
                    base = ".".join([*here, base] if base else here)
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in files else base for alias in node.names]
            for target in targets:
                while target and target not in files:  # import a.b.c of a module a.b's attribute
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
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
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_circle_in_src():
    graph = module_graph(SRC, "vsmpc")
    assert "vsmpc.closed_loop" in graph and "vsmpc.controllers.base" in graph["vsmpc.controllers.mpc"]
    assert circles(graph) == []


def test_the_checker_finds_a_circle(tmp_path):
    pkg = tmp_path / "demo"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from demo.sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..a import x  # a lazy import counts too\n")
    (pkg / "c.py").write_text("import demo.a\n")
    graph = module_graph(tmp_path, "demo")
    assert circles(graph) == [["demo.a", "demo.sub.b"]]


def floors(graph: dict[str, set[str]]) -> tuple[int, list[str]]:
    """The number of floors of an acyclic import graph, the longest chain of imports (a module that
    imports nothing of the package is floor 1), and that chain, top first."""
    memo: dict[str, list[str]] = {}

    def chain(v: str) -> list[str]:
        if v not in memo:
            below = [chain(w) for w in sorted(graph[v])]
            memo[v] = [v, *max(below, key=len, default=[])]
        return memo[v]

    longest = max((chain(v) for v in sorted(graph)), key=len)
    return len(longest), longest


MAX_FLOORS = 16
"""The longest chain of imports between the package's modules (every import counted, top-level, inside
functions and for type checking): 19 before the models became modules and the registries lazy, 15 after,
16 with the compiled loop (``vsmpc.engine``) above the components whose kernels it calls."""


def test_the_package_has_few_floors():
    n, chain = floors(module_graph(SRC, "vsmpc"))
    assert n <= MAX_FLOORS, " -> ".join(chain)


def test_the_floor_count_counts_the_longest_chain():
    graph = {"a": {"b", "c"}, "b": {"c"}, "c": set(), "d": set()}
    assert floors(graph) == (3, ["a", "b", "c"])


def test_importing_vsmpc_and_its_command_line_loads_no_heavy_module():
    """numba, matplotlib, scipy, DAQP and NLopt load when a part that needs them is first used, not before:
    ``import vsmpc``, the command line's parser (``vsmpc --help``) and the loop's classes import none."""
    import subprocess
    import sys

    code = (
        "import sys, vsmpc, vsmpc.cli; vsmpc.cli.build_parser(); vsmpc.ClosedLoop; vsmpc.Agent; vsmpc.replay; "
        "print(sorted(m for m in ('numba', 'matplotlib', 'scipy', 'daqp', 'nlopt') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
