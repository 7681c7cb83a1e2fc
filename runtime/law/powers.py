"""A law's ``acceleration`` with its integer powers written as products, so that the passes vectorise.

numba lowers ``x ** 4`` (a float to an integer literal) by a square-and-multiply loop. Inlined into the
law stepper's passes, that inner loop keeps LLVM from vectorising them (measured on the generated IDM,
``v**4`` and ``(...)**2``: 13-20 ns per car-step against 2 ns for the same F with the products written
out), although LLVM unrolls it afterwards. :func:`expanded` rewrites each ``x ** n`` with n an integer
literal 2..16 as the products of numba's own square-and-multiply, in its order (:func:`power_tree`, so
the value is bitwise numba's), and returns the new Python function for the stepper to compile; a
function without such powers, or whose source cannot be read, is returned unchanged. The generated
module itself is not touched.
"""

from __future__ import annotations

import ast
import copy
import inspect
import textwrap

LARGEST = 16


def power_tree(x: ast.expr, n: int) -> ast.expr:
    """x ** n as numba's square-and-multiply computes it (r = 1.0; repeat: if b & 1: r *= a; b >>= 1; stop at 0;
    a *= a), with 1.0 * a taken as a (exact): a tree of products of copies of x, which LLVM computes once
    (common subexpressions of pure arithmetic)."""
    r, a, b = None, x, n
    while True:
        if b & 1:
            r = a if r is None else ast.BinOp(r, ast.Mult(), copy.deepcopy(a))
        b >>= 1
        if not b:
            return r
        a = ast.BinOp(a, ast.Mult(), copy.deepcopy(a))


class _Powers(ast.NodeTransformer):
    """x ** n (n an integer literal 2..LARGEST) -> power_tree(x, n)."""

    def __init__(self):
        self.changed = False

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        right = node.right
        if (isinstance(node.op, ast.Pow) and isinstance(right, ast.Constant) and type(right.value) is int
                and 2 <= right.value <= LARGEST):
            self.changed = True
            return ast.copy_location(power_tree(node.left, right.value), node)
        return node


def expanded(func):
    """``func`` (a Python function, e.g. a numba dispatcher's ``py_func``) with its integer powers as products,
    compiled in a copy of its module's globals; ``func`` itself where it has none or its source cannot be read."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError, SyntaxError):
        return func
    definition = tree.body[0] if tree.body else None
    if not isinstance(definition, ast.FunctionDef) or func.__closure__:
        return func
    definition.decorator_list = []
    powers = _Powers()
    powers.visit(definition)
    if not powers.changed:
        return func
    ast.fix_missing_locations(tree)
    namespace = dict(func.__globals__)
    exec(compile(tree, inspect.getsourcefile(func) or "<law>", "exec"), namespace)
    new = namespace[definition.name]
    new.__defaults__ = func.__defaults__
    return new
