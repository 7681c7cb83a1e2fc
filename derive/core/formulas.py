"""Named constants as an ordered list of formulas, evaluated at 40 digits or emitted as code.

A family lists its emitted constants as (name, expression) pairs in order of dependence: each
expression is in the generic derivative symbols (U_k, V_k, P_k at h_c), the family's inputs
(such as the drag zeta) and the constants before it, which appear as symbols of their own
name. The same list gives the derivation's 40-digit values (:func:`evaluate_formulas`) and the
compiled ``constants(**values)`` of a parametric model's generated module
(:mod:`derive.codegen.parametric`), so the two cannot disagree by construction.
"""

from __future__ import annotations

import mpmath
import sympy as sp

from .symbols import evaluate


def evaluate_formulas(formulas, inputs: dict, h_c) -> dict[str, mpmath.mpf]:
    """The constants at working precision, from the inputs (derivatives at h_c, model constants); H_C first."""
    out = {"H_C": h_c}
    for name, expr in formulas:
        value = evaluate(expr, {**inputs, **{sp.Symbol(n): v for n, v in out.items()}}) if expr.free_symbols else expr
        out[name] = mpmath.mpc(value) if isinstance(value, mpmath.mpc) else mpmath.mpf(value)  # a constant formula too
    return out
