"""The variables a law F is written in (one set of sympy symbols for the whole family)."""

import sympy

h, dv, v, h_back = sympy.symbols("h dv v h_back", real=True)

VARIABLES = (h, dv, v, h_back)
"""In the order of every compiled kernel's arguments: acceleration(h, dv, v, h_back, *parameters)."""


def derivative(expr: sympy.Expr, var: sympy.Symbol) -> sympy.Expr:
    """d expr / d var of a law's expression, non-smooth ones (Min, Max, Abs, Heaviside) taken piece by piece: the
    DiracDelta that differentiating a step leaves is dropped (it lives on the switching set only, where the
    derivative is not defined; lambdify cannot print it either)."""
    out = sympy.diff(expr, var)
    return out.replace(sympy.DiracDelta, lambda *args: sympy.Integer(0)) if out.has(sympy.DiracDelta) else out
