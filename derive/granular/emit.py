"""Code generation for the granular family: a verified derivation becomes ``generated/NAME.py``.

The constants, SHARED_TANH and the model's kernels (U~, phi, phi', bond, force and, when the
model allows, the one-tanh-per-site forms of :mod:`derive.granular.shared_tanh`), then the
kernels common to every granular model, kept in ``kernels.py.in`` beside this file.
"""

from __future__ import annotations

import sympy as sp

from ..codegen import templates
from ..codegen.module import (
    constants_30_block,
    constants_block,
    dispersion_block,
    header,
    model_block,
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
from .derivation import GRANULAR_CONSTANTS, ZETA_INPUT, GranularDerivation, constant_formulas
from .paper import is_paper_model
from .shared_tanh import check_shared_forms, prefer_tanh, shared_tanh_forms

KERNELS = "granular/kernels.py.in"  # in derive's template environment (derive.codegen.templates)


def render_module(der: GranularDerivation, verification: dict[str, dict]) -> str:
    """The text of ``generated/NAME.py`` for a verified granular derivation.

    For a parametric model the kernels take the parameters as trailing arguments (p_<name>),
    and the module adds PARAMETERS and a compiled constants(**values)."""
    m = der.model
    source = der.parametric or m
    pargs = parameter_arguments(source) if der.parametric else {}
    p = list(pargs.values())
    y, h, t = sp.Symbol("y"), sp.Symbol("h"), sp.Symbol("T")
    u_h, phi_h = (piecewise_form(source.functions[k]).xreplace(pargs) for k in ("U", "phi"))  # clipping included
    U, phi = u_h.subs(H, y), phi_h.subs(H, y)
    zeta = sp.nsimplify(der.zeta)
    njit = NJIT
    functions = dict(source.functions)
    lines = header(m, "granular", [
        "h_n'' = zeta [U((h_{n+1} + h_n)/2) - U((h_n + h_{n-1})/2) - h_n']",
        "        + T [phi'(h_{n+1}) + phi'(h_{n-1}) - 2 phi'(h_n)] + f_n(t)   (eq. 1d_powder, docs/paper_notes.md, item 7):",
    ], functions)
    lines += model_block(m, "granular", functions, is_paper_model(m), "eq. (4.1) with zeta = 2", source.parameters)
    lines += constants_block(GRANULAR_CONSTANTS, der.constants)
    forms = shared_tanh_forms(U, sp.diff(phi, y), y) if not p else None
    if forms is not None:
        check_shared_forms(forms, U, sp.diff(phi, y), y)
    lines += ["# True when U~ and phi' share one tanh per site (derive.granular.shared_tanh): the noisy",
              "# stepper then evaluates site_tanh once per particle and bond_from / force_from from it",
              f"SHARED_TANH = {forms is not None}", ""]
    lines += dispersion_block(der.dispersion, "(zeta, T_c, h_c)")
    lines += constants_30_block(GRANULAR_CONSTANTS, der.constants)
    lines.append("")
    if der.parametric:
        lines += parameter_block(source)
    lines += verification_block(verification)
    body = "\n".join(lines) + "\n"
    u1 = sp.diff(u_h, H).subs(H, h)
    phi2 = sp.diff(phi_h, H, 2).subs(H, h)
    funcs = [
        kernel("U", [y, *p], [prefer_tanh(U)], "Optimal velocity U~ of eq. (1d_powder).", njit),
        kernel("phi", [y, *p], [prefer_tanh(phi)], "Soft-core potential phi.", njit),
        kernel("dphi", [y, *p], [sp.diff(phi, y)], "phi'(y) as sympy writes it (for rhs_reference).", njit),
        kernel("force", [y, *p], [prefer_tanh(sp.diff(phi, y))], "phi'(y), the site term of the collision force.", INLINE_FAST),
        kernel("bond", [y, *p], [prefer_tanh(U)], "U~(y) at a bond midpoint, inlined into rhs.", INLINE_FAST),
        kernel("neutral_curve", [h, *p], [prefer_tanh(u1**2 / phi2)], "T_n(h) = U~'(h)^2 / phi''(h) (section 4).", njit),
        kernel("linear_coefficients", [h, t, *p], [prefer_tanh(u1), prefer_tanh(2 * t * phi2 / zeta)],
                "(c0, D) = (U~'(h), 2 T phi''(h) / zeta): eq. (sigmapm) with a = zeta.", njit),
    ]
    if forms is not None:
        s, s_next = sp.Symbol("s"), sp.Symbol("s_next")
        arg = forms["slope"] * y + forms["offset"]
        funcs += [
            kernel("site_tanh", [y], [sp.tanh(arg)], f"s = tanh({arg}): the one tanh per site of the shared-tanh path.",
                    INLINE_FAST),
            kernel("bond_from", [s, s_next], [forms["bond"]],
                    "U~((y + y_next)/2) from s = site_tanh(y), s_next = site_tanh(y_next) (exact addition formulas).",
                    INLINE_FAST),
            kernel("force_from", [s], [forms["force"]], "phi'(y) from s = site_tanh(y) (exact multiple-angle formulas).",
                    INLINE_FAST),
        ]
    body += tanh_source() + "\n\n" + "\n\n".join(funcs)
    body += "\n" + templates.render(KERNELS, p=templates.parameter_suffix(p))
    if der.parametric:
        formulas = constant_formulas(der.generic)
        table = derivative_table({k: piecewise_form(f) for k, f in source.functions.items()}, 3)
        body += "\n\n" + constants_source(source, table, piecewise_form(source.functions["U"]), formulas, CONDITIONS,
                                           {ZETA_INPUT: der.zeta}, der.critical.scale, tuple(GRANULAR_CONSTANTS))
    return seal(body)
