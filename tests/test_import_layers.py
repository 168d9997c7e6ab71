"""Layers point one way: no import cycle among boatbench's modules (module- or function-level)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Folders of the installed packages: boatbench, and the two mapped into it by pyproject.toml.
PACKAGES = {"boatbench": ROOT / "boatbench", "boatbench.baselines": ROOT / "baselines",
            "boatbench.leaderboard": ROOT / "leaderboard"}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            if "__pycache__" in path.parts or "alembic" in path.parts:
                continue
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            out[name] = path
    return out


def _target(name: str, modules) -> str | None:
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """``module -> modules it imports`` (package ``__init__`` edges only where the package itself is named)."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod if is_pkg else mod.rpartition(".")[0]
                    for _ in range(node.level - 1):
                        base = base.rpartition(".")[0]
                    src = f"{base}.{node.module}" if node.module else base
                else:
                    src = node.module or ""
                names = [f"{src}.{a.name}" if f"{src}.{a.name}" in modules else src for a in node.names]
            for n in names:
                for prefix, pkg in (("leaderboard", "boatbench.leaderboard"), ("baselines", "boatbench.baselines")):
                    if n == prefix or n.startswith(prefix + "."):
                        n = pkg + n[len(prefix):]
                t = _target(n, modules) if n.startswith("boatbench") else None
                if t and t != mod:
                    graph[mod].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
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
            visit(v)
    return out


def test_the_graph_sees_imports_of_every_kind():
    g = import_graph()
    assert "boatbench.records" in g["boatbench.scoring.submission"]          # module level, absolute
    assert "boatbench.scoring.engine.fields" in g["boatbench.scoring.engine.fast"]   # relative
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles():
    # a package's __init__ re-exporting its submodules is not a cycle of the layers
    g = import_graph()
    for mod in g:
        g[mod] = {t for t in g[mod] if not (mod.startswith(t + ".") and _modules()[t].name == "__init__.py")}
    assert cycles(g) == []


#: The layers, bottom up: an import may point to its own layer or one below, never up or sideways.
LAYERS = {"core": 0, "dataset": 1, "synth": 2, "scoring": 2, "baselines": 3, "leaderboard": 4, "annotate": 4,
          "cli": 5}


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else "core"


def test_layers_point_one_way():
    wrong = []
    for mod, targets in import_graph().items():
        if mod == "boatbench.__main__":          # the entry point runs the command line
            continue
        for t in targets:
            a, b = layer(mod), layer(t)
            if a != b and LAYERS[b] >= LAYERS[a]:
                wrong.append(f"{mod} ({a}) imports {t} ({b})")
    assert wrong == [], "\n".join(sorted(wrong))
