"""The size rules of the code base (CONTRIBUTING.md, issue 28), read from the AST of every module of mc/.

* a module has at most :data:`MAX_MODULE_LINES` lines;
* a function (or method) has at most :data:`MAX_FUNCTION_LINES` lines, decorators included and its
  docstring not (documentation is not what the rule limits);
* a function has at most :data:`MAX_PARAMETERS` parameters, every kind counted (positional, keyword-only,
  ``*args``, ``**kwargs``, ``self``).

An exception is named below with its reason, never silent; an exception that no longer applies (the
function shrank, moved or went) fails too, so that the list cannot outlive its reasons.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MC = ROOT / "mc"

MAX_MODULE_LINES = 700
MAX_FUNCTION_LINES = 120
MAX_PARAMETERS = 10

PARAMETER_EXCEPTIONS = {}
"""``path::function`` -> why it has more than :data:`MAX_PARAMETERS` parameters."""

MODULE_EXCEPTIONS = {}
"""``path`` -> why it has more than :data:`MAX_MODULE_LINES` lines."""


def _modules():
    return sorted(p for p in MC.rglob("*.py") if "__pycache__" not in p.parts)


def _functions(path: Path):
    """(qualified name, line, lines, parameters) of every function of a module, nested ones included."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))

    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = child.args
                n_par = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                n_par += (a.vararg is not None) + (a.kwarg is not None)
                first = min([d.lineno for d in child.decorator_list] + [child.lineno])
                doc = child.body[0]
                n_doc = 0
                if (
                    isinstance(doc, ast.Expr)
                    and isinstance(doc.value, ast.Constant)
                    and isinstance(doc.value.value, str)
                ):
                    n_doc = doc.end_lineno - doc.lineno + 1
                name = prefix + child.name
                yield name, child.lineno, child.end_lineno - first + 1 - n_doc, n_par
                yield from walk(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, prefix + child.name + ".")
            else:
                yield from walk(child, prefix)

    yield from walk(tree, "")


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_no_module_over_the_limit():
    over = {}
    for p in _modules():
        n = len(p.read_text(encoding="utf-8").splitlines())
        if n > MAX_MODULE_LINES:
            over[_rel(p)] = n
    unexplained = {k: v for k, v in over.items() if k not in MODULE_EXCEPTIONS}
    assert not unexplained, f"modules over {MAX_MODULE_LINES} lines: {unexplained}"
    stale = sorted(set(MODULE_EXCEPTIONS) - set(over))
    assert not stale, f"MODULE_EXCEPTIONS no longer needed (remove them): {stale}"


def test_no_function_over_the_line_limit():
    long = [
        f"{_rel(p)}:{line} {name} ({n} lines)"
        for p in _modules()
        for name, line, n, _ in _functions(p)
        if n > MAX_FUNCTION_LINES
    ]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"


def test_no_function_over_the_parameter_limit():
    many = {
        f"{_rel(p)}::{name}": (line, n) for p in _modules() for name, line, _, n in _functions(p) if n > MAX_PARAMETERS
    }
    unexplained = {k: v for k, v in many.items() if k not in PARAMETER_EXCEPTIONS}
    assert not unexplained, f"functions over {MAX_PARAMETERS} parameters (path::name: (line, count)): {unexplained}"
    stale = sorted(set(PARAMETER_EXCEPTIONS) - set(many))
    assert not stale, f"PARAMETER_EXCEPTIONS no longer needed (remove them): {stale}"


def test_the_rules_see_what_they_check(tmp_path):
    """The counters on a planted module: a function of 11 parameters and 3 lines (its docstring aside), a
    method with a decorator."""
    src = (
        'def f(a, b, /, c, d=1, *e, g, h=2, i=3, j=4, l=5, **k):\n    """Doc\n    more."""\n'
        "    x = 1\n    return x\n\n"
        "class C:\n    @staticmethod\n    def m(self):\n        pass\n"
    )
    p = tmp_path / "m.py"
    p.write_text(src)
    got = {name: (line, n, n_par) for name, line, n, n_par in _functions(p)}
    assert got == {"f": (1, 3, 11), "C.m": (9, 3, 1)}
