"""sympy expressions to numba source: the printer and the kernel writer.

Floats are printed at full (30-digit) precision, tanh as the emitted vectorisable ``_tanh``
(:mod:`derive.codegen.tanh`), and a kernel computes several expressions of the same
arguments with their common subexpressions shared (sympy's cse).
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

#: Digits of every number printed into generated code and of CONSTANTS_30.
DIGITS = 30

NJIT = "@njit(cache=True, error_model='numpy')"
#: Inlined, fast-math kernels for the hot loops (FAST is defined in every generated module).
INLINE_FAST = "@njit(cache=True, fastmath=FAST, error_model='numpy', inline='always')"


class Printer(PythonCodePrinter):
    """Python code with math.* calls, floats at full (30-digit) precision, and tanh as _tanh."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "standard": "python3"})

    def _print_tanh(self, expr: sp.Expr) -> str:
        return f"_tanh({self._print(expr.args[0])})"


def code(expr: sp.Expr) -> str:
    """Python source of one expression."""
    return Printer().doprint(expr)


def kernel(name: str, args: list[sp.Symbol], outputs: list[sp.Expr], doc: str, decorator: str) -> str:
    """A function computing several expressions of the same arguments with shared subexpressions."""
    numeric = [sp.sympify(e).evalf(DIGITS) for e in outputs]
    replacements, reduced = sp.cse(numeric, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [decorator, f"def {name}({', '.join(map(str, args))}):", f'    """{doc}"""']
    lines += [f"    {sym} = {code(expr)}" for sym, expr in replacements]
    result = ", ".join(code(e) for e in reduced)
    lines.append(f"    return {result}")
    return "\n".join(lines) + "\n"
