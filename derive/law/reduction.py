"""The weakly nonlinear equation of any law near its neutral curve: KdV, or mKdV with the kink-antikink.

Frame and scaling (section 3.2 generalised; Kurtze 2012 treats a general A(h, h', v)). The steady wave
r(xi), xi = n + c t, of x_n'' = F obeys G[r] = 0 (:mod:`derive.law.series`, eq. steady law), with the
linear operator sum_k g_k d^k and the nonlinear coefficients q_e of the monomials r^e0 r'^e1 ...
(all at the uniform flow (h0, V_e(h0)), the control at control_n (1 - side eps^2) and c near c0 = V_e'(h0)).
g0 = F_v (c - c0) exactly, g1 = 0 on the neutral curve (Wilson & Ward's criterion), and the quadratic
coefficient without derivatives is q20 = -F_v V_e''/2 at c = c0 (from d^2/dh^2 F(h, 0, V_e, h) = 0).

KdV (V_e'' != 0). r = eps^2 u(X), X = eps xi, c = c0 + eps^2 dc: with g^ = g/(-F_v) the leading order is
-dc u + g^2 u'' + q^20 u^2 = 0, the soliton u = a sech^2(b X), a = 6 g^2 b^2 / q^20, dc = 4 g^2 b^2; its
amplitude is selected at O(eps) by int u0' (alpha1 u0' + g^3 u0''' + q^21 u0 u0') = 0 (the once-integrated
operator is self-adjoint, zero mode u0'), i.e. 7 alpha1 - 20 g^3 b^2 + 4 q^21 a = 0 with alpha1 the diffusion
g^1 / eps^2 (control and speed shift). In lattice units the evolution equation is
r_t = c0 r_n + dispersive r_nnn + quadratic (r^2)_n + ... (:func:`kdv_coefficients`).

mKdV (V_e'' = 0 at h_c, the inflection: for OV-type laws the neutral curve's extremum). r = eps A sqrt(gamma) R(z),
z = eps k sqrt(gamma) xi, c = c0 (1 - eps^2 gamma): dividing G by its leading size -F_v c0 A eps^3 gamma^(3/2),

    R'' + R - R^3 + beta (R^2)' = K + eps M[R],   k^2 = -F_v c0 / g2,  A^2 = F_v c0 / q30,  beta = q21 A k / (-2 F_v c0),

exactly eq. (steady) (for F = a (U V - v): k^2 = 6, A^2 = 6 c0/|(UV)'''|, the paper's beta). The weight-4 terms
give M[R] / sqrt(gamma) = P + Q / gamma on the basis of :mod:`derive.law.kink`, which carries out the general
solvability; the constants keep the names and meaning of generated/gov_paper.py (:func:`reduce_law`).

The slow time: the one time derivative of G at leading order is F_v d^-1 d_t r (from w = (e^d - 1)^-1 r_t), so
d_T R = d_z{...} with T = k c0 eps^3 gamma^(3/2) t; hence RELAX_C = 2 c0 ALPHA sqrt(gamma*) (k cancels) and
RELAX_WIDTH = 2 (theta+ - theta-) / (k sqrt(gamma*)) (:mod:`derive.traffic.slow` with sqrt 6 -> k).

gamma is measured from c0 at the actual control (the jam moves at c0(control) (1 - eps^2 gamma*)); C0_SHIFT
= -side control_c dc0/dcontrol gives the speed at control_c: C0 (1 - eps^2 gamma*) + eps^2 C0_SHIFT (0 when V_e does
not depend on the control, as for every shipped law).

The side. eps measures the distance into the unstable region: control = control_c (1 - side eps^2), side = +1 for a
law that destabilises as its control decreases (the paper's a, a sensitivity), -1 for one that destabilises as it
grows (a relaxation time tau, F = (V(h) - v)/tau). Only the control's eps^2 shifts (the Q terms of M, C0_SHIFT) carry
the side: the paper's model written in tau = 1/a gives every kink constant of the a form (tau = tau_c (1 + eps^2)
and a = a_c (1 - eps^2) differ at eps^4, beyond the chain).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import mpmath
import sympy as sp

from . import kink, series
from .series import PARTIALS

#: |V_e''| below this fraction of its yardstick counts as zero and the mKdV applies. The yardstick is the larger of
#: sqrt(|V_e' V_e'''|) (the natural size of a second derivative, V/h^2) and the scale of q20's terms over |F_v|;
#: h_c must then be known to about 12 digits (the caller's root finder gives ~30).
QUADRATIC_RTOL = 1e-10
#: |g1| (the long-wave diffusion) above this fraction of its terms' scale: the point is not on the neutral curve.
NEUTRAL_RTOL = 1e-8
#: Guard digits: the reduction works at dps + GUARD digits and returns dps.
GUARD = 10

FV = PARTIALS[(0, 0, 1, 0)]
C0_EXPR = -(PARTIALS[(1, 0, 0, 0)] + PARTIALS[(0, 0, 0, 1)]) / FV
#: monomials of G by name: exponents of (r, r', r'', r''')
MONOMIALS = {"g0": (1, 0, 0, 0), "g1": (0, 1, 0, 0), "g2": (0, 0, 1, 0), "g3": (0, 0, 0, 1), "q20": (2, 0, 0, 0),
             "q21": (1, 1, 0, 0), "q30": (3, 0, 0, 0), "q22a": (1, 0, 1, 0), "q22b": (0, 2, 0, 0), "q31": (2, 1, 0, 0),
             "q40": (4, 0, 0, 0)}


@dataclass(frozen=True)
class Reduction:
    """The reduced equation at the critical point (see :func:`reduce_law`)."""

    kind: str  # "mKdV" | "KdV"
    reason: str  # one sentence for the report
    constants: dict[str, mpmath.mpf]  # mKdV: generated/gov_paper.py's names (not H_C/A_C); KdV: {}
    c_mn: dict[tuple[int, int], mpmath.mpf] | None
    dispersion: tuple[mpmath.mpc, ...]  # sigma_+ = sum_j dispersion[j] theta^j, theta = q (per car)
    kdv: dict[str, mpmath.mpf] | None  # KdV: coefficients and soliton laws (:func:`kdv_coefficients`)
    side: int = 1  # the mKdV's unstable side: the constants hold at control = control_c (1 - side eps^2)


@dataclass(frozen=True)
class _Point:
    """The uniform flow's expansion at one (h0, v0, control)."""

    partials: series.Partials
    c0: mpmath.mpf
    coeff: dict[str, mpmath.mpf]  # MONOMIALS at c = c0
    scale: dict[str, mpmath.mpf]  # the size of each coefficient's terms (for the zero decisions)
    d_c: dict[str, mpmath.mpf]  # d/dc of g1, q20
    d_control: dict[str, mpmath.mpf]  # d/dcontrol at fixed c of g1, q20, c0
    control: sp.Symbol
    control_value: mpmath.mpf


def _fail(func: str, what: str) -> ValueError:
    return ValueError(f"{func}: {what}")


def _control(F: sp.Expr, params: dict, control: sp.Symbol | None, func: str) -> sp.Symbol:
    """The control parameter: given, else the first key of params (the model files list it first)."""
    from .variables import VARIABLES

    if not isinstance(F, sp.Expr):
        raise _fail(func, f"F must be a sympy expression of h, dv, v, h_back, got {type(F).__name__}")
    unknown = F.free_symbols - set(VARIABLES) - set(params)
    if unknown:
        raise _fail(func, f"F has symbols {sorted(map(str, unknown))} that are neither variables nor in params")
    if control is None:
        if not params:
            raise _fail(func, "params is empty: the control parameter (with its critical value) is needed")
        control = next(iter(params))
    if control not in params:
        raise _fail(func, f"control {control} is not in params")
    return control


def _scale(expr: sp.Expr, values: dict, c_value) -> mpmath.mpf:
    """Sum of the absolute values of an expanded coefficient's terms (the yardstick of its zero decision)."""
    terms = sp.Add.make_args(sp.expand(expr))
    return sum((abs(series.evaluate(t, values, c_value)) for t in terms), mpmath.mpf(0))


def _point(F, params, h0, v0, control, func: str) -> _Point:
    """Partials, c0 and every coefficient at one point; refuses points off the uniform flow or the neutral curve."""
    p = series.numeric_partials(F, params, control, h0, v0)
    fv = p.values[(0, 0, 1, 0)]
    f_scale = max(abs(p.values[(0, 0, 0, 0)]), abs(fv * v0), mpmath.mpf(1))
    if abs(p.values[(0, 0, 0, 0)]) > mpmath.mpf(10) ** (10 - mpmath.mp.dps) * f_scale * 1e6:
        raise _fail(func, f"F(h, 0, v, h) = {mpmath.nstr(p.values[(0, 0, 0, 0)], 5)} at h = {mpmath.nstr(h0, 10)}, "
                          f"v = {mpmath.nstr(v0, 10)}: expected the uniform flow v = V_e(h) (F = 0)")
    if not fv < 0:
        raise _fail(func, f"dF/dv = {mpmath.nstr(fv, 5)} at the uniform flow: expected < 0 (a relaxing speed)")
    c0 = series.speed(p.values)
    expansion = series.steady_expansion()
    coeff, scale = {}, {}
    for name, exps in MONOMIALS.items():
        expr = expansion.coefficient(*exps)
        coeff[name] = series.evaluate(expr, p.values, c0)
        scale[name] = _scale(expr, p.values, c0)
    d_c = {n: series.evaluate(sp.diff(expansion.coefficient(*MONOMIALS[n]), series.c), p.values, c0) for n in ("g1", "q20")}
    d_control = {n: series.control_derivative(expansion.coefficient(*MONOMIALS[n]), p, c0) for n in ("g1", "q20")}
    d_control["c0"] = series.control_derivative(C0_EXPR, p, c0)
    point = _Point(p, c0, coeff, scale, d_c, d_control, control, mpmath.mpf(params[control]))
    if abs(coeff["g1"]) > NEUTRAL_RTOL * scale["g1"]:
        raise _fail(func, f"the long-wave diffusion g1 = {mpmath.nstr(coeff['g1'], 5)} is not 0 at h = {mpmath.nstr(h0, 10)}, "
                          f"{control} = {mpmath.nstr(point.control_value, 10)}: expected a point on the neutral curve")
    return point


def _shifts(pt: _Point, name: str, side: int = 1) -> tuple[mpmath.mpf, mpmath.mpf]:
    """The eps^2 coefficients of g1 or q20 at control = control_c (1 - side eps^2), c = c0(control) (1 - eps^2 gamma):
    (from the control, per gamma from the speed)."""
    from_control = -side * pt.control_value * (pt.d_control[name] + pt.d_c[name] * pt.d_control["c0"])
    return from_control, -pt.c0 * pt.d_c[name]


def _dispersion(values: dict, order: int = 4) -> tuple[mpmath.mpc, ...]:
    """sigma_+ = sum k_j theta^j: the root through 0 of sigma^2 - b sigma - cc = 0, b = F_dv (e^{i theta} - 1) + F_v,
    cc = (e^{i theta} - 1)(F_h + F_hb e^{-i theta}) (the ring's linearised law), matched power by power."""
    fh, fdv, fv, fhb = (values[a] for a in ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)))
    e_plus = [mpmath.mpc(0, 1) ** j / factorial(j) for j in range(order + 1)]  # e^{i theta}
    e_minus = [(-mpmath.mpc(0, 1)) ** j / factorial(j) for j in range(order + 1)]
    shift = [e_plus[j] - (j == 0) for j in range(order + 1)]
    b = [fdv * shift[j] + (fv if j == 0 else 0) for j in range(order + 1)]
    back = [fh * (j == 0) + fhb * e_minus[j] for j in range(order + 1)]
    cc = [sum(shift[i] * back[j - i] for i in range(j + 1)) for j in range(order + 1)]
    k = [mpmath.mpc(0)]
    for j in range(1, order + 1):
        rest = sum(k[i] * k[j - i] for i in range(1, j)) - sum(b[i] * k[j - i] for i in range(1, j))
        k.append((rest - cc[j]) / b[0])
    return tuple(k)


def _c_mn(pt: _Point) -> dict[tuple[int, int], mpmath.mpf]:
    """C_mn of the paper's N[r]/a for a law: N = (e^d - 1)[(G - linear part)/(-F_v)] at c = c0, split as in
    :mod:`derive.traffic.nonlinear` (for F = a (U V - v) this is eq. N[r] itself)."""
    from ..traffic.nonlinear import d, power_derivative, total_derivative

    digits = mpmath.mp.dps
    fv = pt.partials.values[(0, 0, 1, 0)]
    nonlinear = sp.Add(*(sp.Float(mpmath.nstr(pt.coeff[n] / -fv, digits), digits) * sp.Mul(*(d[k] ** e for k, e in enumerate(m)))
                         for n, m in MONOMIALS.items() if n.startswith("q")))
    out, deriv = 0, nonlinear
    for j in range(1, 6):
        deriv = sp.expand(total_derivative(deriv))
        out += deriv / factorial(j)
    poly = sp.Poly(sp.expand(out), *d)
    by_key: dict[tuple[int, int], sp.Expr] = {}
    for monom, cf in poly.terms():
        m, n = sum(monom), sum(k * e for k, e in enumerate(monom))
        if m + n <= 5:
            by_key[(m, n)] = by_key.get((m, n), 0) + cf * sp.Mul(*(d[k] ** e for k, e in enumerate(monom)))
    # every (m, n) of eq. N[r] (m >= 2, n >= 1, m + n <= 5) is listed, 0 where the law has no such term
    c_mn = {(m, n): mpmath.mpf(0) for m in range(2, 5) for n in range(1, 6 - m)}
    for (m, n), p in sorted(by_key.items()):
        lead = sp.Poly(p, *d).coeff_monomial(d[0] ** (m - 1) * d[n])
        c_mn[(m, n)] = mpmath.mpf(str(lead / m))
    _ = power_derivative  # the split's other half (remainders) is not part of the contract
    return c_mn


def _mkdv(pt: _Point, side: int) -> dict[str, mpmath.mpf]:
    """The constants of the kink-antikink (names of generated/gov_paper.py) from the coefficients at h_c, at
    control = control_c (1 - side eps^2) (module docstring)."""
    g, fv, c0 = pt.coeff, pt.partials.values[(0, 0, 1, 0)], pt.c0
    s = -fv * c0  # the size of the linear shift term: > 0
    if not g["g2"] > 0:
        raise _fail("reduce_law", f"the dispersive coefficient g2 = {mpmath.nstr(g['g2'], 5)} is not > 0 at h_c: "
                                  "expected a real scale k^2 = -F_v c0/g2 of the kinks")
    if not g["q30"] < 0:
        raise _fail("reduce_law", f"the cubic coefficient V_e''' = {mpmath.nstr(-6 * g['q30'] / fv, 5)} is not < 0 at h_c: "
                                  "the mKdV has no kink on the unstable side")
    k, A = mpmath.sqrt(s / g["g2"]), mpmath.sqrt(-s / g["q30"])
    beta = g["q21"] * A * k / (2 * s)
    g1_control, g1_gamma = _shifts(pt, "g1", side)
    q20_control, q20_gamma = _shifts(pt, "q20", side)
    # M / sqrt(gamma) = P + Q/gamma = -(weight-4 terms of G / norm) / (eps sqrt(gamma))
    P = {kink.R1: -k * g1_gamma / s, kink.R3: -g["g3"] * k**3 / s, kink.RR2: -g["q22a"] * A * k**2 / s,
         kink.R1SQ: -g["q22b"] * A * k**2 / s, kink.R2: -q20_gamma * A / s, kink.R2R1: -g["q31"] * A**2 * k / s,
         kink.R4: -g["q40"] * A**3 / s}
    Q = {kink.R1: -k * g1_control / s, kink.R2: -q20_control * A / s}
    form = kink.paper_form(P, Q, beta)
    sol = kink.solve(beta, P, Q)
    ve = series.equilibrium_derivatives(pt.partials.values)
    ve = _snap(dict(enumerate(ve)), max(abs(x) for x in ve[1:]))
    form = {**form, **_snap({n: form[n] for n in ("RHO23", "RHO32", "RHO41")}, max(abs(x) for x in (*P.values(), *Q.values())))}
    gs = sol.gamma_star
    if not gs > 0:  # e.g. an inflection of V_e where the neutral curve has no extremum (a model file's h_c_guess)
        raise _fail("reduce_law", f"the selected gamma* = {mpmath.nstr(gs, 5)} is not > 0: no kink-antikink pair (its "
                                  "amplitude sqrt(gamma* A^2) would be imaginary)")
    out = {"C0": c0, "HIROTA": c0 / (k * form["ETA"]), "UV3": ve[3], "UV4": ve[4], "BETA": beta, "ETA": form["ETA"],
           "RHO23": form["RHO23"], "RHO32": form["RHO32"], "RHO41": form["RHO41"],
           "THETA_PLUS": sol.theta_plus, "THETA_MINUS": sol.theta_minus,
           "GAMMA_PLUS": sol.gamma_plus, "GAMMA_MINUS": sol.gamma_minus, "GAMMA_STAR": gs, "ALPHA": sol.alpha,
           "AMPLITUDE_FACTOR": A**2, "AMPLITUDE": mpmath.sqrt(gs * A**2),
           "RELAX_C": 2 * c0 * sol.alpha * mpmath.sqrt(gs),
           "RELAX_WIDTH": 2 * (sol.theta_plus - sol.theta_minus) / (k * mpmath.sqrt(gs))}
    for kink_side, th in (("PLUS", sol.theta_plus), ("MINUS", sol.theta_minus)):
        p = 1 / th**2  # I_n = sqrt(pi) Gamma(p/2 + n) / Gamma(p/2 + n + 1/2), eq. (alpha)
        for n in range(3):
            out[f"I{n}_{kink_side}"] = mpmath.sqrt(mpmath.pi) * mpmath.gamma(p / 2 + n) / mpmath.gamma(p / 2 + n + mpmath.mpf(1) / 2)
    extra = _snap({n: form[n] for n in ("X_DR", "X_RR", "X_RR_GAMMA")}, max(abs(x) for x in (*P.values(), *Q.values())))
    out.update({"K": k, **extra, **_snap({"C0_SHIFT": -side * pt.control_value * pt.d_control["c0"]}, c0)})
    return out


def _kdv(pt: _Point) -> dict[str, mpmath.mpf]:
    """The KdV coefficients in lattice units and, where the O(eps) selection has a solution, the soliton laws."""
    g, fv = pt.coeff, pt.partials.values[(0, 0, 1, 0)]
    hat = {n: v / -fv for n, v in g.items()}
    g1_control, _ = _shifts(pt, "g1")
    d1_control, d1_c = g1_control / -fv, pt.d_c["g1"] / -fv
    out = {"speed": pt.c0, "dispersive": hat["g2"], "quadratic": hat["q20"], "fourth": hat["g3"],
           "quadratic_dispersive": hat["q21"], "diffusion": d1_control, "diffusion_per_speed": d1_c,
           "speed_of_control": -pt.control_value * pt.d_control["c0"]}
    if hat["q20"] == 0:
        return out
    den = 20 * hat["g3"] - 24 * hat["q21"] * hat["g2"] / hat["q20"] - 28 * d1_c * hat["g2"]
    if den == 0 or d1_control == 0:
        return out
    b2 = 7 * d1_control / den
    side = 1 if b2 > 0 else -1
    b2 = abs(b2)
    out.update({"control_side": mpmath.mpf(side), "amplitude": 6 * hat["g2"] * b2 / hat["q20"],
                "width": 1 / mpmath.sqrt(b2), "speed_shift": 4 * hat["g2"] * b2 + side * out["speed_of_control"]})
    return out


def _yardstick(pt: _Point) -> mpmath.mpf:
    """The size against which V_e''/2 is compared (QUADRATIC_RTOL)."""
    ve3 = series.equilibrium_derivatives(pt.partials.values, 3)[3]
    return max(mpmath.sqrt(abs(pt.c0 * ve3)) / 2, pt.scale["q20"] / -pt.partials.values[(0, 0, 1, 0)])


def kdv_coefficients(F: sp.Expr, params: dict, h0, v0, *, dps: int = 30, control: sp.Symbol | None = None) -> dict:
    """The KdV equation at a point (h0, v0 = V_e(h0)) of the neutral curve (params' control at its neutral value there).

    Lattice units (n the car index, t the law's time, r the headway deviation). The KdV itself (frame n + c0 t,
    control = control_n (1 - eps^2)):

        r_t = speed r_n + dispersive r_nnn + quadratic (r^2)_n + eps^2 diffusion r_nn + ...,   quadratic = V_e''(h0)/2

    (speed, dispersive and diffusion are the exact ring dispersion's i theta, -i theta^3 and -theta^2 coefficients;
    for F = a (V(h) - v): V', V'/6 and -V'/2, eq. dispersion). A travelling wave r(xi), xi = n + c t, obeys the
    once-integrated steady equation divided by -F_v, whose next terms (weight 5) are

        eps^2 (diffusion + diffusion_per_speed (c - c0)) r' + fourth r''' + quadratic_dispersive r r':

    'fourth' and 'quadratic_dispersive' belong to that steady equation (eliminating the fast mode makes 'fourth'
    differ from the dispersion's theta^4 coefficient); they select the soliton. Where the selection (module docstring) has a
    solution: the soliton r = eps^2 amplitude sech^2(eps (n + c t) / width), c = speed + eps^2 speed_shift, exists at
    control = control_n (1 - control_side eps^2) (control_side = +1: below the curve; the linearly unstable side
    where it equals the module's CONTROL_SIDE).
    'speed_of_control' = -control_n dc0/dcontrol. On a ring of N cars at mean headway h0 the background under the
    soliton is h0 + delta, delta = -2 eps amplitude width / N, and the speed is measured from V_e'(h0 + delta)
    (tests/runtime/law/test_kdv_lattice.py holds these laws against the exact lattice). ValueError off the uniform flow or
    off the neutral curve.
    """
    control = _control(F, params, control, "kdv_coefficients")
    with mpmath.workdps(dps + GUARD):
        pt = _point(F, params, mpmath.mpf(h0), mpmath.mpf(v0), control, "kdv_coefficients")
        out = _kdv(pt)
    return {k: +v for k, v in _at(out, dps).items()}


def _snap(values: dict, scale) -> dict:
    """Values below 10^(5 - dps) of the scale set to exactly 0 (dps = the caller's digits, mp.dps - GUARD): the
    noise of quantities that vanish (C21 at the inflection, the extra M terms of a U, V law; h_c itself is known to
    about dps digits) is not a number of the model."""
    floor = mpmath.mpf(10) ** (5 + GUARD - mpmath.mp.dps) * scale
    return {k: (0 * v if abs(v) < floor else v) for k, v in values.items()}


def _at(values: dict, dps: int) -> dict:
    with mpmath.workdps(dps):
        return {k: +v for k, v in values.items()}


def reduce_law(F: sp.Expr, params: dict, h_c, v_c, *, dps: int = 30, control: sp.Symbol | None = None,
               side: int = 1) -> Reduction:
    """The weakly nonlinear equation of the law F at its critical point (h_c, v_c = V_e(h_c), params' control critical).

    ``control``: the control parameter (default: the first key of params); ``side``: the mKdV's unstable side,
    control = control_c (1 - side eps^2) (+1: the law destabilises as the control decreases; -1: as it grows).
    KdV unless the quadratic coefficient V_e''/2 vanishes (below QUADRATIC_RTOL of its yardstick); then the mKdV and
    its kink-antikink constants, with the names and meaning of generated/gov_paper.py: C0 = V_e', HIROTA (D_h for
    the U, V form; c0/(K ETA) in general), UV3 = V_e''', UV4 = V_e'''' (= (UV)''', (UV)''''), BETA, ETA, RHO23,
    RHO32, RHO41 (eq. M), THETA_PLUS/MINUS, GAMMA_PLUS/MINUS, GAMMA_STAR, ALPHA, AMPLITUDE_FACTOR (A^2), AMPLITUDE,
    RELAX_C, RELAX_WIDTH, I0..I2_PLUS/MINUS; and for any law K (the kinks' scale, sqrt 6 for U, V), X_DR, X_RR,
    X_RR_GAMMA (M's terms outside eq. M's form: 0 for U, V), C0_SHIFT (module docstring). ValueError (one line) for a
    point off the uniform flow or off the neutral curve, or an mKdV without kinks.
    """
    control = _control(F, params, control, "reduce_law")
    if side not in (1, -1):
        raise _fail("reduce_law", f"side must be +1 or -1 (control = control_c (1 - side eps^2)), got {side!r}")
    with mpmath.workdps(dps + GUARD):
        pt = _point(F, params, mpmath.mpf(h_c), mpmath.mpf(v_c), control, "reduce_law")
        fv = pt.partials.values[(0, 0, 1, 0)]
        quadratic = pt.coeff["q20"] / -fv
        dispersion = _dispersion(pt.partials.values)
        c_mn = _c_mn(pt)
        c_mn = _snap(c_mn, max(abs(x) for x in c_mn.values()))
        dispersion = tuple(_snap(dict(enumerate(dispersion)), max(abs(x) for x in dispersion)).values())
        if abs(quadratic) <= QUADRATIC_RTOL * _yardstick(pt):
            constants = _mkdv(pt, side)
            reason = (f"the KdV quadratic coefficient V_e''/2 vanishes at h_c = {mpmath.nstr(h_c, 12)} (|V_e''/2| = "
                      f"{mpmath.nstr(abs(quadratic), 3)}, below {QUADRATIC_RTOL:g} of its yardstick), so the cubic term balances "
                      "the dispersion: mKdV, with the kink-antikink pair and its selected gamma*")
            kind, kdv = "mKdV", None
        else:
            constants, kind, kdv = {}, "KdV", _kdv(pt)
            reason = (f"the KdV quadratic coefficient V_e''/2 = {mpmath.nstr(quadratic, 6)} is not 0 at h_c = "
                      f"{mpmath.nstr(h_c, 12)} (not an inflection point of V_e): KdV, with solitons of amplitude ~ eps^2; "
                      "no mKdV kink applies")
    with mpmath.workdps(dps):
        return Reduction(kind, reason, {k: +v for k, v in constants.items()}, {k: +v for k, v in c_mn.items()},
                         tuple(+x for x in dispersion), None if kdv is None else {k: +v for k, v in kdv.items()}, side)


def verify_reduction(F: sp.Expr, params: dict, h_c, v_c, red: Reduction, *, control: sp.Symbol | None = None,
                     dps: int = 30) -> dict[str, dict]:
    """Independent checks of ``red`` (VERIFICATION record): :func:`derive.law.reduction_checks.verify_reduction`."""
    from .reduction_checks import verify_reduction as checks

    return checks(F, params, h_c, v_c, red, control=control, dps=dps)
