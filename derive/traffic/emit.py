"""Code generation for the traffic family: a verified derivation becomes ``generated/NAME.py``.

The module holds the constants (doubles plus 30-digit strings), C_MN, DISPERSION, the
VERIFICATION record and numba functions. The lattice right-hand side is one per-site kernel
(U and V of one headway, their common subexpressions shared by sympy's cse) applied by a
fixed loop, so compile time does not depend on N (DESIGN.md, lessons from JiTCODE and PyDy).
The kernels common to every traffic model are kept in ``kernels.py.in`` beside this file.
"""

from __future__ import annotations

import sympy as sp

from ..codegen import templates
from ..codegen.module import (
    as_double,
    constants_30_block,
    constants_block,
    dispersion_block,
    header,
    model_block,
    num,
    seal,
    verification_block,
)
from ..codegen.parametric import constants_source, parameter_arguments, parameter_block
from ..codegen.printer import INLINE_FAST, NJIT, kernel
from ..codegen.tanh import tanh_source
from ..core.pieces import piecewise_form
from ..core.symbols import derivative_table
from ..model import H
from .critical import CONDITIONS
from .derivation import TrafficDerivation, constant_formulas
from .paper import is_paper_model

KERNELS = "traffic/kernels.py.in"  # in derive's template environment (derive.codegen.templates)

#: Constants exported for the traffic family, in this order (DESIGN.md contract).
TRAFFIC_CONSTANTS = (
    "H_C", "A_C", "C0", "HIROTA", "UV3", "UV4", "BETA", "ETA", "RHO23", "RHO32", "RHO41",
    "THETA_PLUS", "THETA_MINUS", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "ALPHA",
    "AMPLITUDE_FACTOR", "AMPLITUDE", "RELAX_C", "RELAX_WIDTH",
    "I0_PLUS", "I1_PLUS", "I2_PLUS", "I0_MINUS", "I1_MINUS", "I2_MINUS",
)  # fmt: skip


def render_module(der: TrafficDerivation, verification: dict[str, dict]) -> str:
    """The text of ``generated/NAME.py`` for a verified traffic derivation.

    For a parametric model the kernels take the parameters as trailing arguments (p_<name>),
    and the module adds PARAMETERS and a compiled constants(**values)."""
    m = der.model
    source = der.parametric or m  # the functions with their free parameters, if any
    pargs = parameter_arguments(source) if der.parametric else {}
    y = sp.Symbol("y")
    u_h, v_h = (piecewise_form(source.functions[k]).xreplace(pargs) for k in ("U", "V"))  # clipping included
    U, V = u_h.subs(H, y), v_h.subs(H, y)
    c0_h = sp.diff(u_h * v_h, H)
    d_h = sp.diff(u_h, H) * v_h - u_h * sp.diff(v_h, H)
    njit = NJIT
    functions = dict(source.functions)
    lines = header(m, "traffic", ["x_n'' = a [U(x_{n+1} - x_n) V(x_n - x_{n-1}) - x_n'], in headway form (eq. rOV2):"],
                    functions)
    lines += model_block(m, "traffic", functions, is_paper_model(m), "eq. (back) with f0 = 1/(1 + tanh 2)",
                         source.parameters)
    lines += constants_block(TRAFFIC_CONSTANTS, der.constants)
    lines.append("# C_mn of eq. (N[r]): N[r]/a = sum s^n C_mn d_x^n r^m + remainders (s = lattice spacing)")
    lines.append("C_MN = {")
    for key, val in sorted(der.c_mn.items()):
        lines.append(f"    {key}: {as_double(val)},")
    lines.append("}")
    lines.append("N_REMAINDERS = {")
    for key, poly in sorted(der.remainders.items()):
        text = str(poly.evalf(17)).replace("r1", "r'").replace("r2", "r''").replace("r3", "r'''")
        lines.append(f"    {key}: {text!r},")
    lines.append("}")
    lines.append("")
    lines += dispersion_block(der.dispersion, "(a_c, h_c)")
    lines += constants_30_block(TRAFFIC_CONSTANTS, der.constants)
    lines.append("C_MN_30 = {")
    for key, val in sorted(der.c_mn.items()):
        lines.append(f"    {key}: {num(val)!r},")
    lines.append("}")
    lines.append("")
    if der.parametric:
        lines += parameter_block(source)
    lines += verification_block(verification)
    body = "\n".join(lines) + "\n"

    h = sp.Symbol("h")
    p = list(pargs.values())
    funcs = [
        kernel("U", [y, *p], [U], "Optimal velocity U of the headway ahead.", njit),
        kernel("V", [y, *p], [V], "Factor V of the headway behind (V = 1: the OV model).", njit),
        kernel("site", [y, *p], [U, V], "U(y) and V(y) with their common subexpressions shared.", INLINE_FAST),
        kernel("site_slopes", [y, *p], [sp.diff(U, y), sp.diff(V, y)], "U'(y) and V'(y) (for Newton solvers).", njit),
        kernel("neutral_curve", [h, *p], [(2 * c0_h**2 / d_h).subs(H, h)],
               "a_n(h) = 2 (UV)'^2 / D_h[U, V], eq. (neutral).", njit),
        kernel("linear_coefficients", [h, *p], [c0_h.subs(H, h), d_h.subs(H, h)],
               "(c0, D_h) = ((UV)', U'V - UV') at headway h.", njit),
    ]
    body += tanh_source() + "\n\n" + "\n\n".join(funcs)
    body += "\n" + templates.render(KERNELS, p=templates.parameter_suffix(p))
    if der.parametric:
        body += "\n\n" + _constants_source(der, source)
    return seal(body)


def _constants_source(der: TrafficDerivation, source) -> str:
    """constants(**values) of a parametric traffic model (derive.codegen.parametric)."""
    formulas = constant_formulas(der.generic)
    needed = set().union(*(expr.free_symbols for _, expr in formulas), *(c.free_symbols for c, _, _ in CONDITIONS))
    order = max(int(str(s)[1:]) for s in needed if str(s)[:1] in "UV" and str(s)[1:].isdigit())
    table = {sym: expr for sym, expr in derivative_table(
        {k: piecewise_form(f) for k, f in source.functions.items()}, order).items()}
    base = piecewise_form(source.functions["U"] * source.functions["V"])
    return constants_source(source, table, base, formulas, CONDITIONS, {}, der.critical.scale, TRAFFIC_CONSTANTS)
