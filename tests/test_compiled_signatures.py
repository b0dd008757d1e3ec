"""No compiled function takes more than eight arguments: what belongs together travels as one
named tuple (estimators/bundles.py, sim/controller_step.py's ``StepWork``, ...), so that two
same-shaped arrays cannot be passed in each other's place. Checked on the source with ``ast``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "shaketable"
MAX_ARGS = 8
# Numba's decorators and wrappers that compile (or inline into compiled code) what they take.
COMPILING = {"njit", "jit", "register_jitable", "overload", "overload_method",
             "overload_attribute", "generated_jit", "cfunc", "vectorize", "guvectorize"}


def _callee(node: ast.expr) -> str | None:
    """The name a decorator or wrapper is called by (``njit``, ``numba.njit(...)``)."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    return None


def _n_args(fn: ast.FunctionDef) -> int:
    a = fn.args
    return (len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None)
            + (a.kwarg is not None))


def compiled_over(source: str, limit: int) -> list[tuple[str, int, int]]:
    """(function, line, argument count) of each compiled function of ``source`` with more than
    ``limit`` arguments: decorated (``@njit``, ``@overload(f)``, ...) or wrapped by name
    (``g = njit(cache=True)(f)``)."""
    tree = ast.parse(source)
    defs = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    compiled = [n for n in defs.values() if any(_callee(d) in COMPILING for d in n.decorator_list)]
    for node in ast.walk(tree):
        # njit(...)(f): the outer call's callee is itself a call of a compiling wrapper
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Call)
                and _callee(node.func) in COMPILING):
            for arg in node.args:
                if isinstance(arg, ast.Name) and arg.id in defs:
                    compiled.append(defs[arg.id])
    return sorted({(n.name, n.lineno, _n_args(n)) for n in compiled if _n_args(n) > limit},
                  key=lambda t: t[1])


def test_the_check_sees_every_compiling_form():
    source = (
        "from numba import njit\nfrom numba.extending import overload, register_jitable\n"
        "@njit(cache=True)\ndef a(p1, p2, p3, p4, p5, p6, p7, p8, p9): pass\n"
        "@register_jitable\ndef b(p1, p2, p3, p4, p5, p6, p7, p8, *rest): pass\n"
        "@overload(len)\ndef c(p1, p2, p3, p4, p5, p6, p7, p8, p9=0): pass\n"
        "def d(p1, p2, p3, p4, p5, p6, p7, p8, p9): pass\n"
        "d_fast = njit(cache=True)(d)\n"
        "@njit\ndef fine(p1, p2, p3, p4, p5, p6, p7, p8): pass\n"
        "def python_only(p1, p2, p3, p4, p5, p6, p7, p8, p9): pass\n"
    )
    assert [name for name, _, _ in compiled_over(source, MAX_ARGS)] == ["a", "b", "c", "d"]


def test_no_compiled_function_takes_more_than_eight_arguments():
    over = [f"{path.relative_to(SRC.parent)}:{line} {name} takes {n} arguments"
            for path in sorted(SRC.rglob("*.py"))
            for name, line, n in compiled_over(path.read_text(), MAX_ARGS)]
    if over:
        pytest.fail(f"compiled functions over {MAX_ARGS} arguments (bundle what belongs "
                    "together in a named tuple):\n" + "\n".join(over))
