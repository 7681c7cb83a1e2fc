"""``constants(**values)`` for a parametric model: every named constant at other parameter values, no sympy.

A model file may leave free symbols with defaults (``parameters = {f0: 0.5}``). Its generated
module then holds the constants at the defaults as usual, ``PARAMETERS``, and a compiled
``constants(**values)``:

1. the critical point, a root of c0'(h) = d^2 (UV)/dh^2 (traffic) or U~''(h) (granular), by a
   safeguarded Newton iteration from the default h_c (a sign change is first bracketed by
   steps of the model's headway scale, then Newton steps that leave the bracket are replaced
   by bisection), ``_critical_point``;
2. the derivatives U^(k), V^(k) (or P^(k)) at that headway, ``_derivatives`` (sympy's
   derivatives of the model's functions, printed with their common subexpressions shared);
3. the family's physical rule at that root (c0 > 0, ...): a value where it fails is refused
   with a ValueError naming the parameter values and the condition;
4. the family's ordered formulas (:mod:`derive.core.formulas`), the same list the 40-digit
   derivation evaluates, printed as straight-line code.

Everything is in double precision; derive checks the result against separate 40-digit
derivations at the ends of ``parameter_ranges`` before it writes the module.
"""

from __future__ import annotations

import sympy as sp

from ..model import H
from . import templates
from .printer import NJIT, code, kernel


def parameter_arguments(model) -> dict[sp.Symbol, sp.Symbol]:
    """The model's parameter symbols -> the argument names of generated functions (p_<name>, so that a
    parameter never collides with a local name of the generated code)."""
    return {sym: sp.Symbol(f"p_{name}", real=True) for name, sym in model.symbols.items()}


def parameter_block(model) -> list[str]:
    """PARAMETERS (the defaults) and PARAMETER_RANGES as plain Python."""
    defaults = ", ".join(f"{k!r}: {float(v)!r}" for k, v in model.parameters.items())
    ranges = ", ".join(f"{k!r}: ({float(lo)!r}, {float(hi)!r})" for k, (lo, hi) in model.parameter_ranges.items())
    return ["# the model's free parameters and their defaults (the constants above hold at the defaults)",
            f"PARAMETERS = {{{defaults}}}", f"PARAMETER_RANGES = {{{ranges}}}",
            "#: the signs the model's symbols declare (symbols(\"a\", positive=True)): runtime.bind refuses a value against them",
            f"PARAMETER_SIGNS = {signs_literal(model)}", ""]


def signs_literal(model) -> str:
    """PARAMETER_SIGNS as a Python literal: {name: "positive" | "nonnegative" | "negative" | "nonpositive"}."""
    return "{" + ", ".join(f"{k!r}: {v!r}" for k, v in model.parameter_signs.items()) + "}"


def constants_source(model, table: dict, base: sp.Expr, formulas, conditions, inputs: dict, scale,
                     names: tuple[str, ...]) -> str:
    """The source of ``_derivatives``, ``_c0_slope``, ``_critical_point``, ``_constants`` and ``constants``.

    table: {U_k: expression of h and the parameters}; base: the function whose derivative is c0;
    formulas: [(name, expression)] in order (H_C implied first); conditions: [(expression, strict, text)],
    each must be > 0 (>= 0 when not strict) at the critical point; inputs: other symbols of the formulas
    with their values (the drag zeta); scale: the default's headway scale; names: the returned constants.
    """
    params = parameter_arguments(model)
    args = ", ".join(map(str, params.values()))
    h = sp.Symbol("h")
    symbols = list(table)
    deriv = kernel("_derivatives", [h, *params.values()], [expr.subs(H, h).xreplace(params) for expr in table.values()],
                   f"{', '.join(map(str, symbols))} at headway h: the inputs of the formulas.", NJIT)
    c0_slope = [sp.diff(base, H, k).subs(H, h).xreplace(params) for k in (2, 3)]
    slope = kernel("_c0_slope", [h, *params.values()], c0_slope,
                   "c0' and c0'' at headway h (the critical point is a root of c0').", NJIT)
    lines = [NJIT, f"def _constants({args}):",
             '    """(status, constants): status 0, or 1 (no critical point near the default), or 2 + the index of',
             '    the first condition of CONDITIONS that fails there."""',
             f"    h_c, found = _critical_point(H_C, {float(scale)!r}, {args})",
             "    if not found:",
             f"        return 1, ({', '.join(['math.nan'] * len(names))},)",
             "    H_C_ = h_c",
             f"    {', '.join(map(str, symbols))} = _derivatives(h_c, {args})"]
    rename = {sp.Symbol("H_C"): sp.Symbol("H_C_")}
    values = {k: v for k, v in inputs.items()}
    for name, expr in formulas:
        target = sp.Symbol(f"{name}_")
        rename[sp.Symbol(name)] = target
        lines.append(f"    {target} = {code(expr.xreplace(values).xreplace(rename).evalf(30))}")
    for k, (expr, strict, _) in enumerate(conditions):
        test = ">" if strict else ">="
        lines += [f"    if not ({code(expr.xreplace(values).xreplace(rename).evalf(30))} {test} 0.0):",
                  f"        return {k + 2}, ({', '.join(['math.nan'] * len(names))},)"]
    lines.append(f"    return 0, ({', '.join(name + '_' for name in names)},)")
    texts = ", ".join(repr(text) for _, _, text in conditions)
    wrapper = "\n" + templates.render("codegen/constants.py.in", names=repr(tuple(names)), texts=texts)
    critical = templates.render("codegen/critical.py.in", params=args)
    return "\n\n".join([deriv, slope, critical, "\n".join(lines) + "\n"]) + wrapper
