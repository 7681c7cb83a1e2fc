"""The slopes of a law at its uniform flow, the string index S and the neutral curve in the control.

The neutral curve p_n(h) is the control value at which S(h, V_e(h), p) changes sign (the long-wave
coefficient k_2 of :mod:`derive.law.linear` vanishes). Where S, written in q = sqrt(p), is a
polynomial whose terms above its lowest power are even in q and of degree 1 in p, p_n is that
closed form (the U, V form: a_n = 2 c0^2 / D_h, eq. neutral); otherwise it is the sign change of S
in p nearest the default on a logarithmic grid of 12 decades around it, refined at the working
precision (and, in the generated module, by a compiled bracketing kernel).
"""

from __future__ import annotations

from dataclasses import dataclass

import mpmath
import numpy as np
import sympy as sp

from . import linear
from .variables import dv, h, h_back, v

P_DECADES = 6  # the neutral value is sought within 10^+-6 of the control's default
_P_POINTS = 241


def slopes(F: sp.Expr) -> dict[sp.Symbol, sp.Expr]:
    """F_h, F_dv, F_v, F_hb at the uniform flow (dv = 0, h_back = h), as expressions of h, v and the parameters.

    A Heaviside step in dv gives the mean of its one-sided slopes (sympy's Heaviside(0) = 1/2); the
    DiracDelta of its derivative only multiplies dv and vanishes there."""
    out = {}
    for sym, var in ((linear.Fh, h), (linear.Fdv, dv), (linear.Fv, v), (linear.Fhb, h_back)):
        d = sp.diff(F, var).replace(sp.DiracDelta, lambda *args: sp.Integer(0))
        out[sym] = d.subs({dv: 0}).subs({h_back: h})
    return out


def full_slopes(F: sp.Expr) -> list[sp.Expr]:
    """F_h, F_dv, F_v, F_hb at any state (h, dv, v, h_back): the acceleration_slopes kernel."""
    return [sp.diff(F, var).replace(sp.DiracDelta, lambda *args: sp.Integer(0)) for var in (h, dv, v, h_back)]


def index_expression(F: sp.Expr) -> sp.Expr:
    """S(h, v, parameters): string unstable iff S > 0 (with F_v < 0)."""
    return linear.string_index().xreplace(slopes(F))


def closed_neutral(S: sp.Expr, p: sp.Symbol) -> sp.Expr | None:
    """p_n as an expression of h and v where S is, in q = sqrt(p), c_m q^m + q^m (c_2k+m q^2k...) of degree 1 in p."""
    q = sp.Symbol("q", positive=True)
    num = sp.numer(sp.together(S.xreplace({p: q**2})))
    try:
        poly = sp.Poly(sp.expand(num), q)
    except sp.PolynomialError:
        return None
    if any(c.has(q) for c in poly.coeffs()):
        return None
    powers = sorted(m[0] for m in poly.monoms())
    low = powers[0]
    rest = [m - low for m in powers]
    if rest != [0, 2]:
        return None
    c_low, c_high = poly.coeff_monomial(q**low), poly.coeff_monomial(q ** (low + 2))
    return sp.factor(sp.together(-c_low / c_high))


@dataclass(frozen=True)
class Neutral:
    """The neutral curve of one law at its parameter values (the control's value kept free)."""

    control: sp.Symbol
    default: mpmath.mpf
    S: sp.Expr  # in h, v and the parameters
    closed_form: sp.Expr | None  # p_n in h, v and the other parameters
    equilibrium: object  # derive.law.equilibrium.Equilibrium (at the default control)
    depends: bool  # V_e depends on the control
    numeric: tuple  # S(h, v, p) lambdified for mpmath and numpy, the other parameters at their values

    def index(self, x, p, speed=None) -> mpmath.mpf:
        """S at headway x and control p (V_e at p when it depends on the control)."""
        eq = self.equilibrium
        if speed is None:
            speed = eq.speed(x) if not self.depends else _speed_at(eq, self.control, p, x)
        return self.numeric[0](mpmath.mpf(x), mpmath.mpf(speed), mpmath.mpf(p))

    def value(self, x) -> mpmath.mpf | None:
        """p_n(x) at the working precision, or None where S does not change sign in p."""
        eq = self.equilibrium
        if self.closed_form is not None and not self.depends:
            subs = {**{k: val for k, val in eq.values.items() if k != self.control}, h: _f(x), v: _f(eq.speed(x))}
            p_n = mpmath.mpf(sp.N(self.closed_form.xreplace(subs), mpmath.mp.dps))
            return p_n if p_n > 0 else None
        bracket = self.bracket(float(x))
        if bracket is None:
            return None
        speed = None if self.depends else eq.speed(x)
        return mpmath.findroot(lambda p: self.index(x, p, speed), bracket, solver="anderson")

    def bracket(self, x: float):
        """The sign change of S in p nearest the default on the logarithmic grid, or None."""
        grid = float(self.default) * np.logspace(-P_DECADES, P_DECADES, _P_POINTS)
        if self.depends:
            with mpmath.workdps(20):
                values = np.array([float(self.index(x, p)) for p in grid])
        else:
            with np.errstate(all="ignore"):
                values = np.asarray(self.numeric[1](x, float(self.equilibrium.speed(x)), grid), dtype=float) * np.ones(len(grid))
        signs = np.sign(values)
        idx = np.where(signs[:-1] * signs[1:] < 0)[0]
        if not idx.size:
            return None
        i = idx[np.argmin(np.abs(idx - _P_POINTS // 2))]
        return mpmath.mpf(grid[i]), mpmath.mpf(grid[i + 1])

    def unstable_below(self, x, p_n) -> bool:
        """True when the flow at headway x is string unstable for control values below p_n (dS/dp < 0)."""
        return mpmath.diff(lambda p: self.index(x, p), p_n) < 0


def _f(x) -> sp.Float:
    return sp.Float(mpmath.nstr(x, mpmath.mp.dps + 5), mpmath.mp.dps + 5)


def _speed_at(eq, control, p, x):
    from dataclasses import replace

    return replace(eq, values={**eq.values, control: sp.Rational(mpmath.nstr(p, mpmath.mp.dps))}).speed(x)


def make_neutral(F: sp.Expr, control: sp.Symbol, equilibrium) -> Neutral:
    S = index_expression(F)
    depends = equilibrium.G.has(control) and (equilibrium.closed_form is None or equilibrium.closed_form.has(control))
    closed = None if depends else closed_neutral(S, control)
    others = {k: val for k, val in equilibrium.values.items() if k != control}
    numeric = tuple(sp.lambdify((h, v, control), S.xreplace(others), module) for module in ("mpmath", "numpy"))
    return Neutral(control, mpmath.mpf(sp.N(equilibrium.values[control], 40)), S, closed, equilibrium, depends, numeric)
