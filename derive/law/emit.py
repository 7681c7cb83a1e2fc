"""Code generation for a law: a verified derivation becomes ``generated/NAME.py``.

The module-specific kernels (F, its slopes, the uniform-flow function G and its v-derivative, the
string index S, V_e' and V_e'', the closed forms where there are some) are printed from sympy with
:func:`derive.codegen.printer.kernel`; the generic part (the Newton kernel of V_e, the neutral-curve
bracket, the exact ring dispersion, the critical-point root and ``constants(**values)``) is the Jinja2
template ``law/module.py.j2`` (rendered in derive's one environment, :mod:`derive.codegen.templates`). Every
kernel takes the parameters as trailing ``p_NAME`` arguments in PARAMETERS order.
"""

from __future__ import annotations

import mpmath
import numpy as np
import sympy as sp

from ..codegen import templates
from ..codegen.module import as_double, constants_30_block, header, model_block, seal, verification_block
from ..codegen.parametric import signs_literal
from ..codegen.printer import NJIT, kernel
from ..core.pieces import piecewise_form
from . import linear
from .derivation import P_DECADES, P_POINTS, LawDerivation
from .variables import derivative, dv, h, h_back, v

#: Constants exported by a law's module, in this order (helper_common.md's contract).
LAW_CONSTANTS = ("H_C", "CONTROL_C", "V_C", "H_MIN", "H_LINEAR", "C0", "VE2", "F_H", "F_DV", "F_V", "F_HB")



#: The kink-antikink constants of an mKdV law (derive.law.reduction.reduce_law; generated/gov_paper.py's names, and
#: K, X_DR, X_RR, X_RR_GAMMA, C0_SHIFT for any law), in this order.
KINK_CONSTANTS = ("HIROTA", "UV3", "UV4", "BETA", "ETA", "RHO23", "RHO32", "RHO41", "THETA_PLUS", "THETA_MINUS",
                  "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "ALPHA", "AMPLITUDE_FACTOR", "AMPLITUDE", "RELAX_C",
                  "RELAX_WIDTH", "I0_PLUS", "I1_PLUS", "I2_PLUS", "I0_MINUS", "I1_MINUS", "I2_MINUS", "K", "X_DR", "X_RR",
                  "X_RR_GAMMA", "C0_SHIFT")


def reduction_of(der: LawDerivation) -> tuple[str, str]:
    """REDUCTION and REDUCTION_REASON (derive.law.derivation._with_reduction)."""
    return der.reduction_kind, der.reduction_reason


def exported_constants(der: LawDerivation) -> dict[str, mpmath.mpf]:
    """Every named constant of the module at 40 digits: LAW_CONSTANTS, then the kink's (mKdV only)."""
    out = {**der.constants, "H_MIN": mpmath.mpf(sp.N(der.h_min.xreplace(der.params), 40))}
    out = {n: out[n] for n in LAW_CONSTANTS}
    if der.reduction_kind == "mKdV":  # the reduction decided V_e''(h_c) = 0 (QUADRATIC_RTOL): the root's noise is no number
        out["VE2"] = mpmath.mpf(0)
    if der.reduction_kind == "mKdV":
        out.update({n: der.reduction.constants[n] for n in KINK_CONSTANTS})
    return out


def exported_kdv(der: LawDerivation) -> dict[str, mpmath.mpf]:
    """KDV: the reduction's KdV coefficients and soliton laws ({} unless KdV)."""
    if der.reduction is None or not der.reduction.kdv:
        return {}
    kdv = dict(der.reduction.kdv)
    if "speed_of_control" in kdv and not der.depends:  # V_e, hence c0, does not depend on the control: exactly 0
        kdv["speed_of_control"] = mpmath.mpf(0)
    return kdv


def _reduction_block(der: LawDerivation) -> list[str]:
    """C_MN (both reductions), KDV (KdV) as Python source."""
    red = der.reduction
    if red is None:
        return ["C_MN = {}", "KDV = {}", ""]
    lines = ["# C_mn of eq. (N[r]) for the law: N[r]/(-F_v) = sum C_mn d_x^n r^m + ... at the critical point", "C_MN = {"]
    lines += [f"    {key!r}: {as_double(val)}," for key, val in sorted(red.c_mn.items())]
    lines.append("}")
    kdv = exported_kdv(der)
    lines += ["# the KdV at the critical point (derive.law.reduction.kdv_coefficients): r_t = speed r_n + dispersive r_nnn",
              "# + quadratic (r^2)_n + eps^2 diffusion r_nn; soliton r = eps^2 amplitude sech^2(eps (n + c t) / width),",
              "# c = speed + eps^2 speed_shift, at control = CONTROL_C (1 - control_side eps^2)", "KDV = {"]
    lines += [f"    {k!r}: {as_double(val)}," for k, val in kdv.items()]
    return [*lines, "}", ""]


def render_module(der: LawDerivation, verification: dict[str, dict]) -> str:
    """The text of ``generated/NAME.py`` for a verified law derivation."""
    m = der.model
    pargs = {sym: sp.Symbol(f"p_{sym.name}", real=True) for sym in der.params}
    P = list(pargs.values())
    ctrl = pargs[der.control]
    eq = der.equilibrium
    lines = header(m, "law", ["x_n'' = F(h_n, dv_n, v_n, h_back_n), h_n = x_{n+1} - x_n, dv_n = v_{n+1} - v_n,",
                              "h_back_n = x_n - x_{n-1}:"], {"F": der.F})
    parameters = {k.name: val for k, val in der.params.items()}
    lines += model_block(m, "law", {"F": der.F}, False, "a general acceleration law", parameters)
    lines[-2:-2] = [f"    'control': {m.control!r},", f"    'critical_kind': {der.critical.kind!r},"]
    consts = exported_constants(der)
    lines += [f"{name} = {_double(val)}" for name, val in consts.items()]
    lines += ["# the unstable side of the control: eps means control = CONTROL_C (1 - CONTROL_SIDE eps^2) (+1: the flow",
              "# destabilises as the control decreases; -1: as it grows, e.g. a relaxation time)",
              f"CONTROL_SIDE = {der.control_side}", ""]
    dispersion = der.reduction.dispersion if der.reduction is not None else der.dispersion
    disp = ", ".join(f"complex({as_double(k.real)}, {as_double(k.imag)})" for k in dispersion)
    lines += ["# the slow root lambda = sum_j DISPERSION[j] theta^j of the exact ring relation at (H_LINEAR, CONTROL_C)",
              f"DISPERSION = ({disp})", ""]
    lines += _reduction_block(der)
    lines += constants_30_block(list(consts), consts)
    lines.append("")
    lines += verification_block(verification)
    body = "\n".join(lines) + "\n"

    def pw(e):
        return piecewise_form(sp.sympify(e)).xreplace(pargs)

    G = eq.G
    ve1, ve2 = eq.derivatives[0], eq.derivatives[1]
    S = der.S
    kernels = [
        kernel("acceleration", [h, dv, v, h_back, *P], [pw(der.F)],
               "F: the acceleration of a car at headway h, speed difference dv, speed v, headway behind h_back.", NJIT),
        kernel("acceleration_slopes", [h, dv, v, h_back, *P], [pw(e) for e in der.full_slopes],
               "(F_h, F_dv, F_v, F_hb) at any state (a step in dv: its one-sided slope away from dv = 0).", NJIT),
        kernel("_uniform", [h, v, *P], [pw(G), pw(derivative(G, v))],
               "G(h, v) = F(h, 0, v, h) without its factors free of h and v, and dG/dv (Newton on V_e).", NJIT),
        kernel("_uniform_slopes", [h, v, *P], [pw(der.slopes[s]) for s in (linear.Fh, linear.Fdv, linear.Fv, linear.Fhb)],
               "(F_h, F_dv, F_v, F_hb) at the uniform flow (h, v) (dv = 0, h_back = h).", NJIT),
        kernel("_index", [h, v, *P], [pw(S)], "The string index S: unstable iff S > 0 (derive.law.linear).", NJIT),
        kernel("_ve_derivatives", [h, v, *P], [pw(ve1), pw(ve2)],
               "V_e' and V_e'' at (h, v = V_e(h)) by implicit differentiation of G(h, V_e(h)) = 0.", NJIT),
        kernel("_extremum", [h, v, *P], [pw(derivative(S, h) + derivative(S, v) * ve1)],
               "S_h + S_v V_e': zero where the neutral curve has its extremum.", NJIT),
        kernel("_h_min", P, [der.h_min.xreplace(pargs) if der.h_min != 0 else sp.Float(0.0)],
               "H_MIN: the law's minimum headway (the model file's h_min, else its singular headway; 0 where it has "
               "none).", NJIT),
    ]
    if eq.closed_form is not None:
        kernels.append(kernel("_speed_closed", [h, *P], [pw(eq.closed_form)], "V_e(h) in closed form.", NJIT))
    if der.neutral_closed is not None:
        kernels.append(kernel("_neutral_closed", [h, v, *P], [pw(der.neutral_closed)],
                              "The neutral control value at (h, v = V_e(h)) in closed form.", NJIT))
    names = [str(p) for p in P]
    args = ", ".join(names)
    reduction, reduction_reason = reduction_of(der)
    text = templates.render("law/module.py.j2",
        parameters="{" + ", ".join(f"{k!r}: {float(val)!r}" for k, val in parameters.items()) + "}",
        parameter_ranges="{" + ", ".join(f"{k!r}: ({float(lo)!r}, {float(hi)!r})"
                                         for k, (lo, hi) in m.parameter_ranges.items()) + "}",
        parameter_signs=signs_literal(m),
        control=m.control, kind=der.critical.kind, reason=der.critical.reason,
        reduction=reduction, reduction_reason=reduction_reason,
        kernels="\n\n".join(kernels), args=args,
        args_q=", ".join("q" if n == str(ctrl) else n for n in names),
        args_q_prev=", ".join("q_prev" if n == str(ctrl) else n for n in names),
        closed_speed=eq.closed_form is not None, closed_neutral=der.neutral_closed is not None,
        depends=der.depends, lower_branch=der.lower_branch,
        v_scale=repr(float(np.median(eq.speeds))), p_default=repr(float(der.params[der.control])),
        decades=P_DECADES, points=P_POINTS, h_scale=repr(_h_scale(der)), constant_names=repr(LAW_CONSTANTS),
        kink_names=repr(KINK_CONSTANTS if der.reduction_kind == "mKdV" else ()),
    )
    return seal(_without_unused_numpy(body + _tanh_if_needed(body + text) + text))


def _without_unused_numpy(code: str) -> str:
    """The module without the header's numpy import when no kernel uses it (a law without tanh: the
    generated modules pass pyflakes, tests/project/test_lint.py)."""
    head, sep, rest = code.partition("import numpy as np\n")
    return code if not sep or "np." in rest else head + rest


def _double(x) -> str:
    """A constant as Python source: the shortest repr of its double, math.nan where there is none."""
    text = as_double(x)
    return "math.nan" if text == "nan" else text


def _h_scale(der: LawDerivation) -> float:
    """The first step of the critical point's search in constants(): a hundredth of H_C (or 1)."""
    x = der.critical.h
    return float(x) / 100 if mpmath.isfinite(x) else 1.0


def _tanh_if_needed(text: str) -> str:
    if "_tanh(" not in text:
        return ""
    from ..codegen.tanh import tanh_source

    return tanh_source() + "\n\n"
