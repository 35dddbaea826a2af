"""The repository's import graph: modules, edges, cycles and imports against the layering.

    python scripts/import_graph.py            # summary table, cycles, upward imports
    python scripts/import_graph.py --edges    # also every edge

Nodes are the modules of the packages `simworld` and `cross` (a package is its `__init__`);
an edge A -> B is an `import B` / `from B import x` anywhere in A (top level or inside a
function), relative imports resolved, `from P import m` counted as an edge to the module P.m
when m is one. The implicit import of a parent package is not an edge. `LAYERS` lists the
layers bottom to top; an edge from a module to one in a higher layer is an upward import.
tests/test_architecture.py asserts 0 cycles and 0 upward imports.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("simworld", "cross")

# Bottom to top. A module belongs to the first layer with a prefix that matches it
# (a prefix "a.b" matches "a.b" and "a.b.*", "=a" only "a"); modules of one layer may import
# each other.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("foundations", ("simworld.geometry", "simworld.classes", "simworld.config",
                     "simworld.stages", "simworld.version", "simworld.paths")),
    ("dataset format, assets", ("simworld.dataset", "simworld.assets")),
    ("scene", ("simworld.scene", "simworld.raycast", "simworld.usd")),
    ("town, render", ("simworld.town", "simworld.render")),
    ("scenario, plan", ("simworld.scenario", "simworld.sampling")),
    ("sample jobs", ("simworld.jobs",)),
    ("executors", ("simworld.executors",)),
    ("generate, exports, library", ("simworld.generate", "simworld.export", "simworld.preview",
                                    "simworld.api")),
    ("cross configs, data", ("cross.config", "cross.data")),
    ("cross models", ("cross.models",)),
    ("cross evaluation", ("cross.evaluation",)),
    ("cross train", ("cross.train",)),
    ("cross analysis", ("cross.analysis",)),
    ("cross experiments", ("cross.experiments",)),
    ("entry points", ("simworld.cli", "simworld.pytest_plugin", "cross.cli", "=simworld",
                      "=cross")),
]


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            out[module_name(p)] = p
    return out


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(mod: str, path: Path, known: dict[str, Path]) -> list[tuple[str, int, bool]]:
    """(imported module, line, inside a function) for every import of the repo's modules."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    found = []

    def visit(node, in_func: bool):
        for child in ast.iter_child_nodes(node):
            f = in_func or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                for a in child.names:
                    name = a.name
                    while name and name not in known:
                        name = name.rpartition(".")[0]
                    if name:
                        found.append((name, child.lineno, in_func))
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(mod, is_pkg, child)
                for a in child.names:
                    sub = f"{target}.{a.name}"
                    name = sub if sub in known else target
                    while name and name not in known:
                        name = name.rpartition(".")[0]
                    if name:
                        found.append((name, child.lineno, in_func))
            visit(child, f)

    visit(tree, False)
    return [(t, line, fn) for t, line, fn in found if t != mod]


def layer_of(mod: str) -> int | None:
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if p.startswith("="):
                if mod == p[1:]:
                    return i
            elif mod == p or mod.startswith(p + "."):
                return i
    return None


def all_imports() -> dict[str, list[tuple[str, int, bool]]]:
    """Every module's imports of the repository's modules, each occurrence (`imports_of`)."""
    known = modules()
    return {mod: imports_of(mod, path, known) for mod, path in known.items()}


def graph(imports=None) -> dict[str, dict[str, tuple[int, bool]]]:
    """module -> {imported module: (line, inside a function)}: one edge per pair, a top-level
    import before one inside a function."""
    g: dict[str, dict[str, tuple[int, bool]]] = {}
    for mod, found in (imports or all_imports()).items():
        g[mod] = {}
        for t, line, fn in found:
            if t not in g[mod] or not fn:
                g[mod][t] = (line, fn)
    return g


def cycles(g) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]
    sys.setrecursionlimit(10000)

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, {}):
            if w not in index:
                strong(w)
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

    for v in sorted(g):
        if v not in index:
            strong(v)
    return out


def upward(g) -> list[tuple[str, str, int]]:
    out = []
    for a, targets in sorted(g.items()):
        la = layer_of(a)
        for b, (line, _) in sorted(targets.items()):
            lb = layer_of(b)
            if la is not None and lb is not None and lb > la:
                out.append((a, b, line))
    return out


def unlayered(g) -> list[str]:
    return [m for m in sorted(g) if layer_of(m) is None]


def function_imports(imports=None) -> list[tuple[str, str, int]]:
    """Every import statement of a repository module made inside a function (each occurrence,
    also one repeating a module-level import)."""
    return [(mod, t, line) for mod, found in sorted((imports or all_imports()).items())
            for t, line, fn in found if fn]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edges", action="store_true")
    args = ap.parse_args(argv)
    imports = all_imports()
    g = graph(imports)
    n_edges = sum(len(t) for t in g.values())
    cyc, up = cycles(g), upward(g)
    print(f"| modules | edges | layers | cycles | upward imports | imports inside functions |")
    print(f"|---|---|---|---|---|---|")
    print(f"| {len(g)} | {n_edges} | {len(LAYERS)} | {len(cyc)} | {len(up)} | "
          f"{len(function_imports(imports))} |")
    for c in cyc:
        print("cycle:", " <-> ".join(c))
    for a, b, line in up:
        print(f"upward: {a}:{line} -> {b}")
    for m in unlayered(g):
        print("not in a layer:", m)
    if args.edges:
        for a, t in sorted(g.items()):
            for b, (line, fn) in sorted(t.items()):
                print(f"{a}:{line} -> {b}{' (in a function)' if fn else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
