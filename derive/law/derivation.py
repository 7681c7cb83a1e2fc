"""A law end to end: equilibrium, linear theory, neutral curve and critical point at 40 digits.

The critical point (H_C, CONTROL_C, V_C) is a point of the neutral curve p_n(h) (the control value at
which the string index S of :mod:`derive.law.linear` changes sign):

* where V_e has an inflection on the branch on which the neutral curve exists, that inflection: the
  quadratic coefficient of the long-wave (KdV) equation, proportional to V_e'' (the kinematic wave
  h_t = V_e(h)_x at leading order), vanishes there, the reduced equation is mKdV, and this is the
  paper's h_c for the U, V form (V_e = UV, (UV)''(h_c) = 0, eq. critical), so CONTROL_C == A_C;
* otherwise the extremum of p_n(h) (the control value beyond which the uniform flow is stable at every
  headway): dp_n/dh = 0, i.e. S_h + S_v V_e' = 0 on the curve. For OV-type laws (F = a (V - v) + ...)
  the two coincide; for the paper's model they do not (a_c = 1.6387 at the inflection, the neutral curve's
  largest value 1.7499 at h = 1.4507), and the paper's is the inflection.

Where V_e depends on the control, V_e'' is taken on the curve, at p_n(h). p_n is the root of S in the control
that bounds the stable end of the control's range (Numeric.bracket); where S has several roots, the flow is stable at
both ends and that branch has no critical point, the lowest root (the lower branch, ``lower_branch``); a law without
a critical point on either says so.

A law whose string index never changes sign in the control (unstable at every headway, or stable
everywhere) has no neutral curve and no critical point: it is derived for its linear map, and the
reason is recorded (``CRITICAL_REASON``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import mpmath
import numpy as np
import sympy as sp

from ..core.pieces import refine_root
from ..core.precision import WORKING_DPS
from ..errors import ModelError
from ..model import Model, parameter_symbol
from . import linear
from .equilibrium import Equilibrium, find_equilibrium
from .load import symbols_of
from .local_branch import NON_SMOOTH, local_branch
from .neutral import closed_neutral, full_slopes, index_expression, slopes
from .reduction import Reduction, reduce_law
from .variables import derivative, dv, h, h_back, v

P_DECADES = 6  # the neutral value is sought within 10^+-6 of the control's default
P_POINTS = 241
_SCAN_POINTS = 400  # headways of the branch at which the neutral curve is sampled for its critical point


@dataclass(frozen=True)
class Critical:
    """The critical point: kind "inflection", "extremum" or "none" (then h, p, v are nan and reason says why)."""

    kind: str
    h: mpmath.mpf
    p: mpmath.mpf
    v: mpmath.mpf
    unstable_below: bool  # the flow is string unstable for control values below the neutral curve
    reason: str


@dataclass(frozen=True)
class LawDerivation:
    """Everything derived for one law at its parameter values (the parameters kept as symbols in the expressions)."""

    model: Model
    F: sp.Expr
    params: dict[sp.Symbol, sp.Rational]  # PARAMETERS order
    control: sp.Symbol
    equilibrium: Equilibrium
    S: sp.Expr  # the string index in h, v and the parameters (at v = V_e(h))
    slopes: dict[sp.Symbol, sp.Expr]  # F_h, F_dv, F_v, F_hb at the uniform flow, in h, v and the parameters
    full_slopes: list[sp.Expr]  # at any state
    neutral_closed: sp.Expr | None  # p_n(h, v, other parameters) where S gives it in closed form
    depends: bool  # V_e depends on the control
    h_min: sp.Expr  # the law's minimum headway: the declared h_min, else its singular headway, or 0
    critical: Critical
    constants: dict[str, mpmath.mpf]
    dispersion: tuple  # k_0..k_4 (mpc) of the slow root at the critical point (or at the default, none)
    has_back: bool
    reduction: Reduction | None = None  # the weakly nonlinear equation at the critical point (None: no reduction)
    reduction_kind: str = "none"  # REDUCTION: "mKdV", "KdV" or "none"
    reduction_reason: str = ""  # REDUCTION_REASON
    reduction_F: sp.Expr | None = None  # the F the reduction expanded: F, or its branch at the critical state
    lower_branch: bool = False  # neutral_curve follows the smallest root of S (stable at both ends; Numeric.bracket)

    @property
    def control_side(self) -> int:
        """CONTROL_SIDE: +1 where the flow destabilises as the control decreases (eps: control = CONTROL_C (1 - eps^2)),
        -1 where it destabilises as the control grows (CONTROL_C (1 + eps^2), e.g. a relaxation time)."""
        return 1 if self.critical.unstable_below else -1

    @property
    def critical_params(self) -> dict[sp.Symbol, sp.Rational]:
        """The parameters with the control at CONTROL_C (the point the reduction is taken at)."""
        return {**self.params, self.control: sp.Rational(mpmath.nstr(self.critical.p, WORKING_DPS + 5))}


# ---------------------------------------------------------------------------------------------
# numbers at the working precision


class Numeric:
    """mpmath functions of a law at its parameter values, the control free (argument p)."""

    def __init__(self, der_parts: dict) -> None:
        self.control = der_parts["control"]
        others = {k: val for k, val in der_parts["params"].items() if k != self.control}
        p = self.control
        eq = der_parts["equilibrium"]
        self.eq = eq
        self.depends = der_parts["depends"]
        # stable at both ends of the control's range: p_n is the largest root of S, or the smallest (lower_branch)
        self.lower_branch = False
        self.default = mpmath.mpf(sp.N(der_parts["params"][p], WORKING_DPS + 5))
        self.G = sp.lambdify((h, v, p), eq.G.xreplace(others), "mpmath")
        self.G_np = sp.lambdify((h, v, p), eq.G.xreplace(others), "numpy")
        self.S = sp.lambdify((h, v, p), der_parts["S"].xreplace(others), "mpmath")
        self.S_np = sp.lambdify((h, v, p), der_parts["S"].xreplace(others), "numpy")
        S = der_parts["S"].xreplace(others)
        ve1 = eq.derivatives[0].xreplace(others)
        self.extremum = sp.lambdify((h, v, p), derivative(S, h) + derivative(S, v) * ve1, "mpmath", cse=True)
        self._others = others
        self._ve: dict[int, object] = {}
        closed = der_parts["neutral_closed"]
        self.closed = None if closed is None else sp.lambdify((h, v), closed.xreplace(others), "mpmath")

    def speed(self, x, p=None):
        """V_e(x) at control p (the default, or where V_e does not depend on it)."""
        if p is None or not self.depends:
            return self.eq.speed(x)
        x, p = mpmath.mpf(x), mpmath.mpf(p)
        estimate = self.speeds_double(float(x), np.array([float(p)]))[0]
        if not np.isfinite(estimate):
            raise ArithmeticError(f"no positive equilibrium at h = {float(x):.6g}, {self.control} = {float(p):.6g}")
        lo, hi = mpmath.mpf(estimate) * (1 - mpmath.mpf("1e-9")), mpmath.mpf(estimate) * (1 + mpmath.mpf("1e-9"))
        def g(y):
            return self.G(x, y, p)

        if mpmath.sign(g(lo)) == mpmath.sign(g(hi)):
            return mpmath.findroot(g, mpmath.mpf(estimate))
        return refine_root(g, lo, hi)

    def speeds_double(self, x: float | np.ndarray, ps: np.ndarray) -> np.ndarray:
        """V_e(x) at each control value of ps, in doubles (V_e depends on the control): the first sign change of G in v
        on the equilibrium's speed grid, then vectorised bisection; nan where there is none. x is one headway, or one
        per control value (an array like ps)."""
        from .equilibrium import _V_GRID

        speeds = _V_GRID[::4]
        x = np.asarray(x, dtype=float)
        column = x[:, None] if x.ndim else x
        with np.errstate(all="ignore"):
            table = np.asarray(self.G_np(column, speeds[None, :], ps[:, None]), dtype=float) * np.ones((len(ps), len(speeds)))
        signs = np.where(np.isfinite(table), np.where(table >= 0, 1.0, -1.0), 0.0)
        changes = (signs[:, :-1] * signs[:, 1:]) < 0
        found = changes.any(axis=1)
        first = np.argmax(changes, axis=1)
        lo, hi = speeds[first].astype(float), speeds[first + 1].astype(float)
        with np.errstate(all="ignore"):
            g_lo = np.asarray(self.G_np(x, lo, ps), dtype=float) * np.ones(len(ps))
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                g_mid = np.asarray(self.G_np(x, mid, ps), dtype=float) * np.ones(len(ps))
                left = np.sign(g_mid) == np.sign(g_lo)
                lo, g_lo = np.where(left, mid, lo), np.where(left, g_mid, g_lo)
                hi = np.where(left, hi, mid)
        return np.where(found, 0.5 * (lo + hi), np.nan)

    def ve_derivative(self, k: int, x, p=None):
        p = self.default if p is None else p
        if k not in self._ve:  # lambdified on first use, with common subexpressions (the expressions grow fast)
            self._ve[k] = sp.lambdify((h, v, self.control), self.eq.derivatives[k - 1].xreplace(self._others), "mpmath",
                                      cse=True)
        return self._ve[k](mpmath.mpf(x), self.speed(x, p), p)

    @cached_property
    def control_grid(self) -> np.ndarray:
        """The control values the sign of S is scanned on: 12 decades around the default, logarithmic."""
        return float(self.default) * np.logspace(-P_DECADES, P_DECADES, P_POINTS)

    def bracket(self, x: float, speed: float | None = None, counts: list | None = None):
        """The sign change of S in p nearest the default on the logarithmic grid (double precision), or None; the
        number of sign changes is appended to counts (several: the neutral curve has several branches there)."""
        grid = self.control_grid
        if self.depends:
            with np.errstate(all="ignore"):
                values = np.asarray(self.S_np(x, self.speeds_double(x, grid), grid), dtype=float) * np.ones(len(grid))
        else:
            speed = float(self.speed(x)) if speed is None else speed
            with np.errstate(all="ignore"):
                values = np.asarray(self.S_np(x, speed, grid), dtype=float) * np.ones(len(grid))
        signs = np.sign(np.nan_to_num(values, nan=0.0))
        idx = np.where(signs[:-1] * signs[1:] < 0)[0]
        if counts is not None:
            counts.append(idx.size)
        if not idx.size:
            return None
        # the sign change bounding the stable end of the control's range (S < 0 there: the control value beyond which
        # the flow at this headway is stable), else the one nearest the default (the kernel neutral_curve does the same)
        finite = signs[signs != 0]
        if finite[-1] < 0 and not (self.lower_branch and finite[0] < 0):
            i = idx[-1]
        elif finite[0] < 0:
            i = idx[0]
        else:
            i = idx[np.argmin(np.abs(idx - P_POINTS // 2))]
        return grid[i], grid[i + 1]

    def inside(self, p) -> bool:
        """p lies inside the control's search range, away from its outermost cells (a root of S found there is the
        range's edge, not the neutral curve: Bando's OV in hc gave hc_n = 2e-6, its range's lower end)."""
        return bool(self.control_grid[1] < float(p) < self.control_grid[-2])

    def refine_double(self, xs: np.ndarray, speeds: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """p_n at the headways xs (their equilibrium speeds at the default) to double precision inside brackets of
        :meth:`bracket`, all at once (bisection in log p, each headway frozen once its bracket is 1e-15 wide): the
        grid's bracket alone (12% wide) is far too coarse to place the neutral curve's extremum. One vectorised
        evaluation per step: where V_e depends on the control, its speeds are re-solved at every step (a loop over
        the headways took 9 s of the IDM's derivation in its time gap T)."""
        xs, lo, hi = (np.array(a, dtype=float) for a in (xs, lo, hi))

        def s(q):
            with np.errstate(all="ignore"):
                speed = self.speeds_double(xs, q) if self.depends else speeds
                return np.asarray(self.S_np(xs, speed, q), dtype=float) * np.ones(len(xs))

        s_lo = s(lo)
        active = np.ones(len(xs), dtype=bool)
        for _ in range(60):
            mid = np.sqrt(lo * hi)
            s_mid = s(mid)
            left = active & (np.sign(s_mid) == np.sign(s_lo))
            right = active & ~left
            lo, s_lo = np.where(left, mid, lo), np.where(left, s_mid, s_lo)
            hi = np.where(right, mid, hi)
            active &= ~(hi - lo <= 1e-15 * hi)
            if not active.any():
                break
        return np.sqrt(lo * hi)

    def neutral(self, x):
        """p_n(x) at the working precision, or None where S does not change sign in p."""
        x = mpmath.mpf(x)
        if self.closed is not None and not self.depends:
            value = self.closed(x, self.speed(x))
            return value if value > 0 else None
        found = self.bracket(float(x))
        if found is None:
            return None
        speed = None if self.depends else self.speed(x)
        return refine_root(lambda q: self.S(x, self.speed(x, q) if speed is None else speed, q),
                           mpmath.mpf(found[0]), mpmath.mpf(found[1]))

    def index_slope(self, x, p) -> mpmath.mpf:
        """dS/dp at (x, p): negative where the flow is unstable below the neutral curve."""
        return mpmath.diff(lambda q: self.S(x, self.speed(x, q), q), p)


# ---------------------------------------------------------------------------------------------


def derive_law(model: Model) -> LawDerivation:
    """Derive a law (module docstring); ModelError for a bad law (no, several or decreasing equilibria ...)."""
    F = model.functions["F"]
    params = symbols_of(model)
    control = parameter_symbol(model.control)
    with mpmath.workdps(WORKING_DPS):
        eq = find_equilibrium(model, F, params)
        uniform_slopes = slopes(F)
        refuse_unrelaxing(model, uniform_slopes, eq)
        S = index_expression(F)
        depends = eq.G.has(control) and (eq.closed_form is None or eq.closed_form.has(control))
        closed = None if depends else closed_neutral(S, control)
        parts = {"control": control, "params": params, "equilibrium": eq, "depends": depends, "S": S,
                 "neutral_closed": closed}
        num = Numeric(parts)
        critical = find_critical(model, num)
        constants, dispersion = _constants(F, params, control, num, critical, eq)
        der = LawDerivation(model, F, params, control, eq, S, uniform_slopes, full_slopes(F), closed, depends,
                            minimum_headway(model, F, params, eq), critical, constants, dispersion, F.has(h_back),
                            lower_branch=num.lower_branch)
        return _with_reduction(der)


def refuse_unrelaxing(model: Model, uniform_slopes: dict[sp.Symbol, sp.Expr], eq: Equilibrium) -> None:
    """Refuse a law whose uniform flow does not relax, at the defaults (its slopes F_h, F_dv, F_v, F_hb at the uniform
    flow, :func:`derive.law.neutral.slopes`): F_v = dF/dv > 0 at a headway of the branch
    (beyond rounding against the other slopes there), or V_e a multiple root of F(h, 0, v, h) = 0 in v, where F_v
    vanishes (F = a (V - v)^3 crashed a root finder of the record: internal error). A car faster than V_e must slow
    down; the linear theory, the dispersion relation and the critical point assume F_v < 0. F_v tending to 0 far out
    on the branch (a gain exp(-h/50)) is no refusal."""
    values = {sym: sp.lambdify((h, v), expr.xreplace(eq.values), "numpy") for sym, expr in uniform_slopes.items()}
    with np.errstate(all="ignore"):
        fs = {sym: np.asarray(fn(eq.grid, eq.speeds), dtype=float) * np.ones(len(eq.grid)) for sym, fn in values.items()}
        local = sum(np.abs(x) for x in fs.values())
        fv = fs[linear.Fv]
        bad = np.where(np.isfinite(fv) & (fv > 1e-9 * local))[0]
    if bad.size:
        i = bad[0]
        raise ModelError(model.source, "F", f"F_v = dF/dv = {fv[i]:.4g} > 0 at the uniform flow h = {eq.grid[i]:.6g}, "
                                            f"v = V_e = {eq.speeds[i]:.6g}: a car faster than V_e must slow down (F_v < 0)")
    # a multiple root: G_v at the root vanishes while G's secant across it does not (for a simple root they agree)
    g = sp.lambdify((h, v), eq.G.xreplace(eq.values), "numpy")
    g_v = sp.lambdify((h, v), derivative(eq.G, v).xreplace(eq.values), "numpy")
    mid = len(eq.grid) // 2
    x, u = eq.grid[mid], eq.speeds[mid]
    d = 1e-4 * max(abs(u), 1e-12)
    with np.errstate(all="ignore"):
        secant = (float(g(x, u + d)) - float(g(x, u - d))) / (2 * d)
        slope = float(g_v(x, u))
    if np.isfinite(secant) and secant != 0 and abs(slope) < 1e-2 * abs(secant):
        raise ModelError(model.source, "F", f"F_v = dF/dv = 0 at the uniform flow h = {x:.6g}: V_e = {u:.6g} is a multiple "
                                            "root of F(h, 0, v, h) = 0 in v, so a car faster than V_e does not relax to it "
                                            "(F_v < 0 needed)")


def _with_reduction(der: LawDerivation) -> LawDerivation:
    """The derivation with its reduction (:func:`derive.law.reduction.reduce_law`) at the critical point: KdV, mKdV,
    or none (no critical point; F not smooth at the uniform flow; the mKdV without kinks), with the reason. A law
    with non-smooth functions that are smooth at the critical state is reduced on their active branches there
    (:mod:`derive.law.local_branch`)."""
    if der.critical.kind == "none":
        rough = sorted({type(f).__name__ for f in der.F.atoms(*NON_SMOOTH)})
        return _no_reduction(der, (f"F is not smooth at the uniform flow ({', '.join(rough)}), and the KdV / mKdV "
                                   "expansion needs its derivatives there; " if rough else "") + der.critical.reason)
    F, smooth_note = der.F, ""
    if der.F.atoms(*NON_SMOOTH):
        state = {h: der.critical.h, h_back: der.critical.h, dv: 0, v: der.critical.v, **der.critical_params}
        local = local_branch(der.F, {k: x if isinstance(x, sp.Basic) else sp.Float(mpmath.nstr(x, WORKING_DPS + 5),
                                                                                 WORKING_DPS + 5)
                                     for k, x in state.items()}, dps=WORKING_DPS)
        if local.expr is None:
            return _no_reduction(der, f"F is not smooth at the uniform flow of the critical point ({', '.join(local.at_state)} "
                                      "switches there), and the KdV / mKdV expansion needs its derivatives there")
        F = local.expr
        smooth_note = (f"; F's {', '.join(local.replaced)} switch away from the critical state, so the expansion uses "
                       "their branches there")
    try:
        red = reduce_law(F, der.critical_params, der.critical.h, der.critical.v, dps=WORKING_DPS, control=der.control,
                         side=der.control_side)
    except ValueError as exc:
        return _no_reduction(der, str(exc))
    return replace(der, reduction=red, reduction_kind=red.kind, reduction_reason=red.reason + smooth_note, reduction_F=F)


def _no_reduction(der: LawDerivation, why: str) -> LawDerivation:
    return replace(der, reduction_kind="none", reduction_reason=f"no weakly nonlinear reduction: {why} (the linear theory "
                   "and the exact lattice still apply)")


def minimum_headway(model: Model, F: sp.Expr, params: dict, eq: Equilibrium) -> sp.Expr:
    """H_MIN, where cars have collided: the model file's ``h_min`` (a car length) where it gives one, else the singular
    headway. A declared h_min below the singular headway (F undefined above it) or above the start of the uniform flow's
    branch (a flow of collided cars) is refused."""
    singular = singular_headway(F, params, eq.domain[0])
    if model.h_min is None:
        return singular
    declared, floor = float(model.h_min.xreplace(params)), float(singular.xreplace(params))
    if declared < floor:
        raise ModelError(model.source, "h_min", f"= {declared:g} lies below the law's singular headway {floor:g}, where "
                                                f"F is undefined: give h_min >= {floor:g}")
    if declared > eq.domain[0]:
        raise ModelError(model.source, "h_min", f"= {declared:g} lies above the headway where the law's uniform flow "
                                                f"begins ({eq.domain[0]:.6g}): those flows would be of collided cars")
    return model.h_min


def singular_headway(F: sp.Expr, params: dict, low: float) -> sp.Expr:
    """H_MIN: the largest real headway at which F (in uniform flow) is singular below the branch, else 0: a root of a
    denominator that is a polynomial in h with coefficients free of the speeds (the IDM's h - l; a singularity whose
    place moves with v is none)."""
    G = F.subs({dv: 0}).subs({h_back: h})
    # the denominators inside Min, Max, Abs ... too (together does not reach into them: IDM+'s (s*/s)^2 in a Min)
    dens = [sp.denom(sp.together(G))] + [node.base for node in sp.preorder_traversal(G)
                                         if isinstance(node, sp.Pow) and node.exp.is_negative]
    best, best_value = sp.Integer(0), 0.0
    factors = {f for den in dens for f in sp.Mul.make_args(sp.factor_terms(den))}
    for factor in sorted(factors, key=sp.default_sort_key):
        base = factor.base if isinstance(factor, sp.Pow) else factor
        if not base.has(h):
            continue
        # a polynomial in h whose roots are headways (free of v and dv): sympy's solve of the rest (the smooth Gipps
        # law's V_s = -b T + sqrt(...) in a denominator) took longer than any user waits, for a root that moves with v
        try:
            poly = sp.Poly(base, h)
        except sp.PolynomialError:
            continue
        if any(c.has(h, v, dv, h_back) for c in poly.coeffs()):
            continue
        try:
            roots = sp.solve(poly.as_expr(), h)
        except NotImplementedError:
            continue
        for r in roots:
            value = complex(sp.N(r.xreplace(params)))
            if abs(value.imag) < 1e-12 and best_value < value.real <= low:
                best, best_value = r, value.real
    return best


def find_critical(model: Model, num: Numeric) -> Critical:
    """The critical point (module docstring) at the working precision. Where S changes sign more than once in the
    control at some headways and the branch searched first has none, the lower branch is searched (Numeric.bracket);
    without a critical point on either, the reason says so."""
    counts: list[int] = []
    critical = _find_critical(model, num, counts)
    several = int(sum(c > 1 for c in counts))
    if critical.kind != "none" or not several:
        return critical
    # the other branch: the smallest root of S where the flow is stable at both ends of the control's range (the FVDM
    # in C1: the window of unstable C1 opens at C1 = 0.705 / V2 as C1 grows, on its lower edge)
    num.lower_branch = True
    lower = _find_critical(model, num, [])
    if lower.kind != "none":
        return replace(lower, reason=lower.reason + f" (on the lower branch of the neutral curve, the smallest root of the "
                                                    f"string index in {num.control}; the upper one has no critical point)")
    num.lower_branch = False
    note = (f" (the string index changes sign {max(counts)} times in {num.control} at {several} of the {len(counts)} "
            "headways scanned: the neutral curve has several branches there; the one bounding the stable end of the "
            f"{num.control} range and, where the flow is stable at both ends, the lowest were searched)")
    return replace(critical, reason=critical.reason + note)


def _find_critical(model: Model, num: Numeric, counts: list[int]) -> Critical:
    eq = num.eq
    grid = eq.grid
    take = np.unique(np.linspace(0, len(grid) - 1, min(_SCAN_POINTS, len(grid))).astype(int))
    xs, speeds = grid[take], eq.speeds[take]
    p_n = np.full(len(xs), np.nan)
    brackets = [num.bracket(float(x), float(s), counts) for x, s in zip(xs, speeds, strict=True)]
    at = np.array([b is not None for b in brackets], dtype=bool)
    if at.any():
        lo, hi = (np.array([b[j] for b in brackets if b is not None]) for j in (0, 1))
        p_n[at] = num.refine_double(xs[at], speeds[at], lo, hi)
    nan = mpmath.mpf("nan")
    if not np.isfinite(p_n).any():
        with np.errstate(all="ignore"):
            s_default = np.asarray(num.S_np(xs, speeds, float(num.default)), dtype=float) * np.ones(len(xs))
        which = "string unstable" if np.nanmax(s_default) > 0 and np.nanmin(s_default) > 0 else "string stable"
        lo, hi = float(num.default) * 10.0**-P_DECADES, float(num.default) * 10.0**P_DECADES
        reason = (f"{which} at every headway of [{eq.domain[0]:.4g}, {eq.domain[1]:.4g}] for every {num.control} in "
                  f"[{lo:.3g}, {hi:.3g}]: no neutral curve, no critical point")
        return Critical("none", nan, nan, nan, False, reason)
    # the inflection of V_e on the neutral curve: V_e''(h) at the control p_n(h) (where V_e depends on the control, an
    # inflection at the default control is none on the curve)
    ve2_np = sp.lambdify((h, v, num.control), eq.derivatives[1].xreplace(num._others), "numpy", cse=True)
    on_curve = num.speeds_double(xs, p_n) if num.depends else speeds
    with np.errstate(all="ignore"):
        ve2 = np.asarray(ve2_np(xs, on_curve, p_n if num.depends else float(num.default)), dtype=float) * np.ones(len(xs))
    ve2[~np.isfinite(p_n)] = np.nan
    # V_e'' at rounding level is no sign: a V_e linear in pieces (IDM+: min(v0, (h - l - s0)/T)) has no inflection
    ve1 = np.abs(eq.slopes[take])
    tiny = 1e-8 * np.nanmax(ve1) / np.abs(xs) if np.isfinite(ve1).any() else np.zeros(len(xs))  # V_e'' ~ V_e' / h
    ve2[np.abs(ve2) <= tiny] = np.nan
    kept = np.isfinite(ve2)
    brackets = _sign_changes(xs[kept], ve2[kept])
    if brackets:
        candidates = []
        for lo, hi in brackets:
            x = refine_root(lambda y: num.ve_derivative(2, y, num.neutral(y) if num.depends else None),
                            mpmath.mpf(lo), mpmath.mpf(hi))
            p = num.neutral(x)
            # not where V_e falls at p_n (a control V_e depends on), nor at the edge of the control's range
            if p is not None and num.inside(p) and num.ve_derivative(1, x, p) > 0:
                candidates.append((x, p))
        candidates = _chosen_window(model, candidates)
        if candidates:
            # the first inflection the flow meets as the control moves into the unstable side: the largest neutral
            # value where the flow destabilises as the control decreases, the smallest where it does as it grows;
            # h_c_guess (the model file's) picks the nearest instead
            below = [bool(num.index_slope(x, p) < 0) for x, p in candidates]
            side = 1 if sum(below) * 2 >= len(below) else -1
            if model.h_c_guess is not None or model.h_c_bracket:
                x, p = (min(candidates, key=lambda c: abs(c[0] - model.h_c_guess)) if model.h_c_guess is not None
                        else max(candidates, key=lambda c: side * c[1]))
                _refuse_a_far_extremum(model, num, x, p, side)
            else:
                x, p = max(candidates, key=lambda c: side * c[1])
                _refuse_ties(model, num, candidates, (x, p))
            kink = _kink(num, x, p)
            if kink is None:
                return _point("inflection", num, x, p, "V_e''(h_c) = 0: the quadratic coefficient of the KdV equation "
                                                       "vanishes (mKdV point)")
            return _at_kink(num, x, p, kink, "V_e'' changes sign")
    finite = np.isfinite(p_n)
    i_max, i_min = int(np.nanargmax(p_n)), int(np.nanargmin(p_n))
    x0 = xs[i_max]
    unstable_below = num.index_slope(mpmath.mpf(x0), mpmath.mpf(p_n[i_max])) < 0
    i = i_max if unstable_below else i_min
    values = p_n[finite]
    if len(values) >= 3 and np.ptp(values) <= 1e-9 * np.max(np.abs(values)):
        reason = (f"the neutral curve is flat: {num.control}_n = {values[0]:.6g} at every headway of the branch "
                  f"[{eq.domain[0]:.4g}, {eq.domain[1]:.4g}] where it exists (the string stability does not depend on "
                  "h): no critical point")
        return Critical("none", nan, nan, nan, bool(unstable_below), reason)
    if i == 0 or i == len(xs) - 1 or not (finite[i - 1] and finite[i + 1]):
        edge = ("an end of the branch" if i in (0, len(xs) - 1) else "an end of the headways where it exists "
                "(the flow is string stable for every control value beyond)")
        reason = (f"the neutral curve {num.control}_n(h) has no interior extremum on the branch "
                  f"[{eq.domain[0]:.4g}, {eq.domain[1]:.4g}] and V_e no inflection: no critical point (its "
                  f"{'largest' if unstable_below else 'smallest'} value on the scan, {num.control}_n = {p_n[i]:.6g}, is at "
                  f"h = {xs[i]:.6g}, {edge})")
        return Critical("none", nan, nan, nan, bool(unstable_below), reason)

    def slope(y):
        p = num.neutral(y)
        return num.extremum(y, num.speed(y, p), p)

    x = refine_root(slope, mpmath.mpf(xs[i - 1]), mpmath.mpf(xs[i + 1]))
    p = num.neutral(x)
    if p is None or not num.inside(p):
        lo, hi = num.control_grid[0], num.control_grid[-1]
        reason = (f"the neutral curve {num.control}_n(h) has its extremum on the scan at h = {mpmath.nstr(x, 8)} at the edge "
                  f"of the range searched, {num.control} in [{lo:.3g}, {hi:.3g}]: no critical point")
        return Critical("none", nan, nan, nan, bool(unstable_below), reason)
    d = mpmath.mpf("1e-6") * abs(x)
    around = [num.neutral(x - d), num.neutral(x + d)]
    if any(q is None or abs(q - p) > mpmath.mpf("1e-3") * abs(p) for q in around):
        # the scan's largest (smallest) value sits where the neutral value the bracket finds jumps from one root of S
        # in the control to another (S changes sign more than once in p there): an end of a branch, not an extremum
        values = ", ".join("none" if q is None else mpmath.nstr(q, 6) for q in around)
        reason = (f"the neutral curve {num.control}_n(h) has no smooth interior extremum on the branch "
                  f"[{eq.domain[0]:.4g}, {eq.domain[1]:.4g}]: its {'largest' if unstable_below else 'smallest'} value "
                  f"on the scan, {num.control}_n = {mpmath.nstr(p, 6)} at h = {mpmath.nstr(x, 8)}, is where it jumps to "
                  f"another root of the string index in {num.control} ({values} on either side): no critical point")
        return Critical("none", nan, nan, nan, bool(unstable_below), reason)
    kink = _kink(num, x, p)
    if kink is not None:
        return _at_kink(num, x, p, kink, f"the neutral curve {num.control}_n(h) has its extremum")
    return _point("extremum", num, x, p, f"d{num.control}_n/dh = 0: the extremum of the neutral curve "
                                         "(V_e has no inflection where the neutral curve exists)")


def _chosen_window(model: Model, candidates: list) -> list:
    """The inflections inside the model file's h_c_bracket (all of them without one)."""
    if not model.h_c_bracket:
        return candidates
    lo, hi = model.h_c_bracket
    inside = [c for c in candidates if lo <= c[0] <= hi]
    if not inside:
        where = ", ".join(mpmath.nstr(c[0], 8) for c in candidates)
        raise ModelError(model.source, "h_c_bracket", f"({lo:g}, {hi:g}) holds none of V_e's inflections where the "
                                                      f"neutral curve exists (h = {where})")
    return inside


def _refuse_a_far_extremum(model: Model, num: Numeric, x, p, side: int) -> None:
    """The chosen inflection must be where the instability appears first as the control moves into the unstable side:
    a largest neutral value (side +1) or a smallest (side -1), not the opposite extremum between two of them."""
    d = mpmath.mpf("1e-4") * abs(x)
    around = [num.neutral(x - d), num.neutral(x + d)]
    if any(q is None for q in around):
        return
    curvature, slope = around[0] + around[1] - 2 * p, around[1] - around[0]
    # an extremum (the slope's difference far below the curvature's) of the wrong kind; a monotone neutral curve there
    # (a law whose F_dv varies with h moves a_n's extremum off V_e's inflection) is no reason to refuse
    if side * curvature > 0 and abs(slope) < abs(curvature):
        kind = "smallest" if side == 1 else "largest"
        raise ModelError(model.source, "h_c_bracket" if model.h_c_guess is None else "h_c_guess",
                         f"the inflection of V_e it selects, h = {mpmath.nstr(x, 8)}, is a {kind} value of the neutral curve "
                         f"({num.control}_n = {mpmath.nstr(p, 8)}): the flow destabilises first elsewhere, not a critical "
                         "point; choose another inflection")


def _refuse_ties(model: Model, num: Numeric, candidates: list, chosen: tuple) -> None:
    """Several inflections with the same neutral value (to 1e-9): nothing tells which the flow meets first."""
    ties = [c for c in candidates if abs(c[0] - chosen[0]) > 1e-9 * max(1, abs(chosen[0]))
            and abs(c[1] - chosen[1]) <= 1e-9 * abs(chosen[1])]
    if ties:
        where = ", ".join(mpmath.nstr(x, 8) for x in sorted([chosen[0], *(c[0] for c in ties)]))
        raise ModelError(model.source, "F", f"several inflections of V_e qualify as the critical point with the same "
                                            f"neutral value {num.control}_n = {mpmath.nstr(chosen[1], 8)} (h = {where}); "
                                            "set h_c_bracket = (low, high) or h_c_guess = h0 in the model to choose one")


def _kink(num: Numeric, x, p) -> tuple[int, mpmath.mpf, mpmath.mpf] | None:
    """(k, V_e^(k) just below x, just above x) where V_e^(k), k = 1 or 2, jumps at x: a Max, Min, Piecewise ... of the
    uniform flow's F switches at (x, V_e(x)) (derive.law.local_branch) and the one-sided values differ by an amount that
    does not shrink with the distance from x (a smooth V_e's do, in proportion). None where V_e is C^2 at x."""
    G = num.eq.G.xreplace(num._others)
    state = {h: sp.Float(mpmath.nstr(x, WORKING_DPS), WORKING_DPS), v: sp.Float(mpmath.nstr(num.speed(x, p), WORKING_DPS),
             WORKING_DPS), num.control: sp.Float(mpmath.nstr(p, WORKING_DPS), WORKING_DPS)}
    if not G.atoms(*NON_SMOOTH) or local_branch(G, state, dps=WORKING_DPS).expr is not None:
        return None
    d = mpmath.mpf("1e-6") * abs(x)
    for k in (1, 2):
        def f(y, k=k):
            return num.ve_derivative(k, y, p)

        try:
            big, small = abs(f(x + d) - f(x - d)), abs(f(x + d / 10) - f(x - d / 10))
            scale = abs(num.ve_derivative(1, x, p)) / abs(x) ** (k - 1)
        except (ArithmeticError, ValueError, ZeroDivisionError):
            return None
        if big > mpmath.mpf("1e-9") * scale and small > big / 2:
            return k, f(x - d), f(x + d)
    return None


def _at_kink(num: Numeric, x, p, jump, what: str) -> Critical:
    """No critical point: what would make one happens where V_e' or V_e'' jumps (the weakly nonlinear theory and the
    critical point need V_e smooth there)."""
    nan = mpmath.mpf("nan")
    k, below, above = jump
    reason = (f"{what} at a kink of V_e, h = {mpmath.nstr(x, 8)} (V_e{chr(39) * k} jumps from {mpmath.nstr(below, 6)} to "
              f"{mpmath.nstr(above, 6)} there, {num.control} = {mpmath.nstr(p, 6)}): no smooth critical point")
    return Critical("none", nan, nan, nan, bool(num.index_slope(x, p) < 0), reason)


def _point(kind: str, num: Numeric, x, p, reason: str) -> Critical:
    """The critical point (x, p), or none where V_e falls there at that control (a control that V_e depends on can
    make it fall where it rises at the default: a car-following law needs V_e' >= 0)."""
    unstable_below = bool(num.index_slope(x, p) < 0)
    slope = num.ve_derivative(1, x, p)
    if not slope > 0:
        nan = mpmath.mpf("nan")
        return Critical("none", nan, nan, nan, unstable_below,
                        f"the {'inflection of V_e' if kind == 'inflection' else 'extremum of the neutral curve'} on the "
                        f"neutral curve, h = {mpmath.nstr(x, 8)}, {num.control} = {mpmath.nstr(p, 8)}, is where V_e "
                        f"falls at that {num.control} (V_e' = {mpmath.nstr(slope, 6)}): no critical point of a "
                        "car-following law")
    return Critical(kind, x, p, num.speed(x, p), unstable_below, reason)


def _sign_changes(xs: np.ndarray, values: np.ndarray) -> list[tuple[float, float]]:
    out = []
    for i in range(len(xs) - 1):
        a, b = values[i], values[i + 1]
        if np.isfinite(a) and np.isfinite(b) and a * b < 0:
            out.append((float(xs[i]), float(xs[i + 1])))
    return out


def _constants(F, params, control, num: Numeric, critical: Critical, eq: Equilibrium):
    """H_C, CONTROL_C, V_C, C0 = V_e'(h_c), VE2, VE3, the slopes there, and the dispersion coefficients k_0..k_4."""
    out = {"H_C": critical.h, "CONTROL_C": critical.p, "V_C": critical.v}
    if critical.kind == "none":
        # the linear constants at a representative point: the steepest V_e of the branch, default control
        steep = np.nan_to_num(eq.slopes, nan=-np.inf)
        top = float(np.max(steep))
        # the first headway within rounding of the steepest: a V_e linear in h (Helly, CTH, a Gipps-type safe speed)
        # has its "steepest" point anywhere, and at 1e8 m F_h and F_v vanish and the dispersion series with them
        i = int(np.argmax(steep >= top - 1e-6 * abs(top)))
        x = mpmath.mpf(float(eq.grid[i]))
        p = num.default
    else:
        x, p = critical.h, critical.p
    speed = num.speed(x, p)
    out["H_LINEAR"] = x  # where the linear constants below hold (H_C, or the steepest V_e without a critical point)
    values = {**{k: val for k, val in params.items() if k != control}}
    at = {h: _float(x), v: _float(speed), control: _float(p)}
    slope_values = {k: mpmath.mpf(sp.N(e.xreplace(values).xreplace(at), WORKING_DPS))
                    for k, e in slopes(F).items()}
    out["C0"] = num.ve_derivative(1, x, p)
    out["VE2"] = num.ve_derivative(2, x, p)
    out["VE3"] = num.ve_derivative(3, x, p)
    for sym, name in ((linear.Fh, "F_H"), (linear.Fdv, "F_DV"), (linear.Fv, "F_V"), (linear.Fhb, "F_HB")):
        out[name] = slope_values[sym]
    dispersion = linear.dispersion_values(*(slope_values[s] for s in (linear.Fh, linear.Fdv, linear.Fv, linear.Fhb)))
    return out, dispersion


def _float(x) -> sp.Float:
    return sp.Float(mpmath.nstr(x, WORKING_DPS + 5), WORKING_DPS + 5)
