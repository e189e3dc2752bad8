"""The layers import only downward, and no module imports itself through others (AST-based).

Layers, lowest first: ground (errors, constants, status codes, output contract, paths, version) ->
core (numba kernels) -> model (case, nominal program, set-up, one run) -> campaign (specs, sampling,
execution, dataset) -> analysis (verdict, envelopes, sensitivity, report) -> face (CLI, pipeline and
the public API in ``mc/__init__.py``).  Every ``import`` counts, also one inside a function: a lazy
import is still a dependency.  The analysis reads what the campaign wrote, so it may import only the
campaign's dataset readers (:mod:`mc.campaign.dataset_store`, which itself imports ground only) and ground.

``python tests/test_layers.py [ROOT]`` prints the module map (which module imports which, with
layers) of the checkout at ROOT (default: this one).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

LAYERS = ("ground", "core", "model", "campaign", "analysis", "face")
ANALYSIS_MAY_IMPORT = {"mc.campaign.dataset_store"}
"""Modules of a lower layer than ``ground`` that the analysis may import: the dataset reader."""

ROOT = Path(__file__).resolve().parents[1]

# where the files were before the layering (commit 73a1bba), to print the map of that checkout
_OLD = {
    "mc.case": "model",
    "mc.nominal": "model",
    "mc.geosetup": "model",
    "mc.simulate": "model",
    "mc.cli": "face",
    "mc.campaign.cli": "face",
    "mc.campaign.__main__": "face",
    "mc.report.cli": "face",
    "mc.report.pipeline": "face",
    "mc.report.__main__": "face",
}


def layer_of(mod: str) -> str:
    parts = mod.split(".")
    if mod in _OLD:
        return _OLD[mod]
    if mod in ("mc", "mc.__main__") or parts[1] == "cli":
        return "face"
    packages = {"core": "core", "model": "model", "campaign": "campaign", "analysis": "analysis", "report": "analysis"}
    return packages.get(parts[1], "ground")  # ground: mc/errors.py, mc/constants.py, ...


def modules(root: Path) -> dict[str, Path]:
    out = {}
    for p in sorted((root / "mc").rglob("*.py")):
        rel = p.relative_to(root).with_suffix("").parts
        out[".".join(rel[:-1] if rel[-1] == "__init__" else rel)] = p
    return out


def imports_of(mod: str, path: Path, known: set[str]) -> set[str]:
    """The mc modules that ``mod`` imports (``from pkg import name`` counts as pkg.name if that is a module)."""
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            names = [f"{src}.{a.name}" if f"{src}.{a.name}" in known else src for a in node.names]
        else:
            continue
        for n in names:
            while n and n not in known:  # import mc.x.y.z where z is an attribute
                n = n.rpartition(".")[0]
            if n.startswith("mc") and n != mod:
                found.add(n)
    return found


def module_map(root: Path = ROOT) -> dict[str, set[str]]:
    mods = modules(root)
    return {m: imports_of(m, p, set(mods)) for m, p in mods.items()}


def violations(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for m, deps in sorted(graph.items()):
        lm = LAYERS.index(layer_of(m))
        for d in sorted(deps):
            ld = LAYERS.index(layer_of(d))
            if d == "mc" and layer_of(m) != "face":
                bad.append(f"{m} imports the package root mc (the public API, face layer)")
            elif ld > lm:
                bad.append(f"{m} ({LAYERS[lm]}) imports {d} ({LAYERS[ld]})")
            elif layer_of(m) == "analysis" and ld not in (0, lm) and d not in ANALYSIS_MAY_IMPORT:
                bad.append(f"{m} (analysis) imports {d} ({LAYERS[ld]}): the analysis reads the dataset only")
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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


def format_map(graph: dict[str, set[str]]) -> str:
    rows = sorted(graph, key=lambda m: (LAYERS.index(layer_of(m)), m))
    return "\n".join(f"{layer_of(m):<8} {m:<24} -> {', '.join(sorted(graph[m])) or '-'}" for m in rows)


def test_layers_import_downward_only():
    bad = violations(module_map())
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_no_import_cycles():
    found = cycles(module_map())
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_layering_check_finds_upward_imports_and_cycles():
    graph = {"mc.core.a": {"mc.model.b"}, "mc.model.b": {"mc.core.a"}, "mc.analysis.c": {"mc.model.b"}}
    assert len(violations(graph)) == 2
    assert cycles(graph) == [["mc.core.a", "mc.model.b"]]


if __name__ == "__main__":
    root = Path(sys.argv[1]).resolve() if len(sys.argv) > 1 else ROOT
    g = module_map(root)
    print(format_map(g))
    v, c = violations(g), cycles(g)
    print(f"\n{len(v)} upward import(s):" + "".join(f"\n  {x}" for x in v))
    print(f"{len(c)} cycle(s):" + "".join(f"\n  {' <-> '.join(x)}" for x in c))
