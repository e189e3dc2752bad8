"""numpydoc on the public API of mc.analysis and mc.campaign (CONTRIBUTING.md, issue 28).

Public: every function a module of those packages names in its ``__all__`` and defines itself.  Each
has a docstring with a numpydoc ``Parameters`` section naming every parameter (``self`` aside; a
line may name several, ``k_a, n_a : int``), and a ``Returns`` (or ``Yields``) section unless it
returns nothing.  Read from the AST: nothing is imported.

A module not converted yet is named in :data:`PENDING` with its reason; a pending module that passes
fails too, so that the list only shrinks.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mc/analysis", "mc/campaign")

PENDING = {}
"""``path`` -> why its public functions lack numpydoc sections today."""

_SECTION = r"^\s*{}\n\s*-{{3,}}\s*$"


def _public_functions(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    names = []
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            names = [e.value for e in node.value.elts if isinstance(e, ast.Constant)]
    defs = {n.name: n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
    return [defs[n] for n in names if n in defs]


def _documented_names(doc: str) -> set[str]:
    """The parameter names of the Parameters section (``a, b : type`` names both; ``*args`` / ``**kw``)."""
    m = re.search(_SECTION.format("Parameters"), doc, re.M)
    if not m:
        return set()
    rest = doc[m.end() :]
    end = re.search(r"^\s*\w[\w ]*\n\s*-{3,}\s*$", rest, re.M)  # the next section
    block = rest[: end.start()] if end else rest
    indent = min((len(line) - len(line.lstrip()) for line in block.splitlines() if line.strip()), default=0)
    out = set()
    for line in block.splitlines():
        if line.strip() and len(line) - len(line.lstrip()) == indent:
            head = line.split(" : ")[0]
            out.update(n.strip().lstrip("*") for n in head.split(","))
    return out


def _own_nodes(fn):
    """The nodes of a function's body, not those of the functions and lambdas defined inside it."""
    todo = list(ast.iter_child_nodes(fn))
    while todo:
        node = todo.pop()
        yield node
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            todo.extend(ast.iter_child_nodes(node))


def _problems(fn: ast.FunctionDef) -> list[str]:
    doc = ast.get_docstring(fn) or ""
    a = fn.args
    params = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs if x.arg not in ("self", "cls")]
    params += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    out = []
    if params:
        have = _documented_names(doc)
        if not have:
            out.append("no Parameters section")
        else:
            missing = [p for p in params if p not in have]
            if missing:
                out.append(f"undocumented: {', '.join(missing)}")
    returns_none = isinstance(fn.returns, ast.Constant) and fn.returns.value is None
    gives = any(
        isinstance(x, (ast.Yield, ast.YieldFrom)) or (isinstance(x, ast.Return) and x.value is not None)
        for x in _own_nodes(fn)
    )
    if gives and not returns_none:
        if not (re.search(_SECTION.format("Returns"), doc, re.M) or re.search(_SECTION.format("Yields"), doc, re.M)):
            out.append("no Returns section")
    return out


def _report() -> dict[str, list[str]]:
    bad: dict[str, list[str]] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            for fn in _public_functions(path):
                probs = _problems(fn)
                if probs:
                    bad.setdefault(rel, []).append(f"{fn.name}: {'; '.join(probs)}")
    return bad


def test_public_functions_have_numpydoc():
    bad = _report()
    unexplained = {k: v for k, v in bad.items() if k not in PENDING}
    assert not unexplained, f"public functions without numpydoc sections: {unexplained}"


def test_pending_modules_are_still_pending():
    bad = _report()
    done = sorted(k for k in PENDING if k not in bad)
    assert not done, f"these modules pass now: remove them from PENDING: {done}"


def test_the_checker_sees_what_it_checks(tmp_path):
    """A planted module: a documented function passes, a missing parameter and a missing Returns fail."""
    p = tmp_path / "m.py"
    p.write_text(
        '__all__ = ["good", "bad"]\n'
        "def good(k_a, n_a, *, x=1, **kw):\n"
        '    """Doc.\n\n    Parameters\n    ----------\n    k_a, n_a : int\n        Counts.\n'
        '    x : int\n        X.\n    **kw\n        More.\n\n    Returns\n    -------\n    int\n        One.\n    """\n'
        "    return 1\n"
        "def bad(a, b):\n"
        '    """Doc.\n\n    Parameters\n    ----------\n    a : int\n        A.\n    """\n'
        "    return a\n"
    )
    got = {fn.name: _problems(fn) for fn in _public_functions(p)}
    assert got == {"good": [], "bad": ["undocumented: b", "no Returns section"]}
