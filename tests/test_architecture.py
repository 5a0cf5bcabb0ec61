"""The package's shape: no import cycle between modules or between folders (every import counted, also inside
functions), the stages that use a trained model reach it through amdcli/artifact (never train/ or the release
tooling in zoo/), and no `git` or `subprocess` in the installed package."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "amdcli"


def _graph() -> dict[str, set[str]]:
    mods = {}
    for p in PKG.rglob("*.py"):
        name = ".".join(p.relative_to(PKG.parent).with_suffix("").parts).removesuffix(".__init__")
        mods[name] = p
    graph = {}
    for name, path in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("amdcli"):
                deps |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("amdcli")}
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def _folder(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 else None


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state, stack = {}, []

    def visit(v):
        state[v] = 1
        stack.append(v)
        for w in graph.get(v, ()):
            if state.get(w) == 1:
                return stack[stack.index(w):] + [w]
            if w not in state and (found := visit(w)):
                return found
        state[v] = 2
        stack.pop()
        return None

    for v in graph:
        if v not in state and (found := visit(v)):
            return found
    return None


def test_no_import_cycle_between_modules_or_folders():
    graph = _graph()
    assert _cycle(graph) is None
    folders: dict[str, set[str]] = {}
    for m, deps in graph.items():
        for d in deps:
            a, b = _folder(m), _folder(d)
            if a and b and a != b:
                folders.setdefault(a, set()).add(b)
    assert _cycle(folders) is None


def test_stages_reach_a_trained_model_through_artifact_only():
    graph = _graph()
    users = [m for m in graph if _folder(m) in ("predict", "cluster", "evaluate", "workspace", "artifact")]
    bad = {m: sorted(d for d in graph[m] if _folder(d) in ("train", "zoo")) for m in users + ["amdcli.info"]}
    assert {m: d for m, d in bad.items() if d} == {}


def test_no_git_or_subprocess_in_the_package():
    hits = [p.relative_to(PKG).as_posix() for p in PKG.rglob("*.py")
            if "subprocess" in p.read_text() or '"git"' in p.read_text()]
    assert hits == []
