"""The steady lattice equation of a law, expanded in long waves: generic in F's partial derivatives.

A travelling wave of x_n'' = F(h_n, dv_n, v_n, h_{n-1}) in the frame xi = n + c t has the headway
h + r(xi) and the speed V + w(xi) (V = V_e(h)). The car index is continuous, so x_{n+1} - x_n = h + r
gives r_t = w(xi + 1) - w(xi) = (e^d - 1) w with d = d/dxi, and steadiness (d_t = c d) gives
(e^d - 1) w = c d r, i.e.

    w = c B(d) r + w0,   B(d) = d / (e^d - 1) = sum_n B_n d^n / n!   (Bernoulli numbers, B_1 = -1/2),

with a constant drift w0 (B(d) is the inverse of the average over one car, so for a constant r the
speed is V + c r + w0). The car's equation c d w = F then reads, with dv = v_{n+1} - v_n = r_t = c d r,

    G[r] = F(h + r, c r', V + w0 + c B(d) r, h + e^{-d} r) - c^2 d B(d) r = 0.            (steady law)

G is the once-integrated steady equation (the role of eq. steady's integration constant is played by
F_v w0). Expanding F in Taylor series about (h, 0, V, h) with the generic partial derivatives
F_ijkl = d^(i+j+k+l) F / dh^i ddv^j dv^k dh_back^l, G becomes a polynomial in r, r', r'', ... whose
coefficients are polynomials in c and the F_ijkl. With r ~ eps and d ~ eps (the mKdV scaling of
eq. scaling) the monomial r^(k) has weight k + 1; :func:`steady_expansion` keeps every monomial of
weight <= WEIGHT (the mKdV's leading weight 3 and its O(eps) correction, weight 4, which also hold
every KdV term). The expansion is exact arithmetic in sympy's sparse polynomial ring over QQ.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import product
from math import factorial
from pathlib import Path

import mpmath
import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.rings import ring

from ..core.cache import cached

#: Highest weight kept: r^(k) has weight k + 1 (r ~ eps, d ~ eps).
WEIGHT = 4
#: F's partial derivatives up to this total order enter G to weight WEIGHT.
F_ORDER = WEIGHT

c = sp.Symbol("c", real=True)  # the frame speed (cars per unit time): xi = n + c t
r = sp.symbols(f"r0:{WEIGHT}")  # r, r', r'', r''' at the point xi


def partial_index() -> list[tuple[int, int, int, int]]:
    """Multi-indices (i, j, k, l) of d/dh, d/ddv, d/dv, d/dh_back with 1 <= i + j + k + l <= F_ORDER."""
    return [a for a in product(range(F_ORDER + 1), repeat=4) if 1 <= sum(a) <= F_ORDER]


def partial_symbol(alpha: tuple[int, int, int, int]) -> sp.Symbol:
    """The symbol F_ijkl of one partial derivative of F at the uniform flow."""
    return sp.Symbol("F_" + "".join(map(str, alpha)), real=True)


PARTIALS = {alpha: partial_symbol(alpha) for alpha in partial_index()}


@dataclass(frozen=True)
class SteadyExpansion:
    """G[r] = sum over monomials of coefficient * monomial, weight <= WEIGHT (F_v w0 apart)."""

    terms: dict[tuple[int, ...], sp.Expr]  # exponents of (r, r', r'', r''') -> polynomial in c and the F_ijkl

    def coefficient(self, *exponents: int) -> sp.Expr:
        """The coefficient of r^e0 r'^e1 r''^e2 r'''^e3 (0 when absent)."""
        key = tuple(exponents) + (0,) * (WEIGHT - len(exponents))
        return self.terms.get(key, sp.Integer(0))


def _expand() -> SteadyExpansion:
    """Carry out the Taylor expansion of eq. (steady law) to weight WEIGHT in the polynomial ring."""
    alphas = partial_index()
    R, E, C, *rest = ring((sp.Symbol("E"), c, *r, *(PARTIALS[a] for a in alphas)), QQ)
    D, Fs = rest[:WEIGHT], dict(zip(alphas, rest[WEIGHT:], strict=True))

    def trunc(p):
        return R({m: v for m, v in p.items() if m[0] <= WEIGHT})

    bern = [QQ.convert(sp.bernoulli(n) if n != 1 else sp.Rational(-1, 2)) for n in range(WEIGHT + 1)]
    # each r^(k) carries E^(k+1): E counts the weight
    deriv = [E ** (k + 1) * D[k] for k in range(WEIGHT)]
    delta_h = deriv[0]
    delta_dv = C * deriv[1]
    delta_v = C * sum((bern[n] / factorial(n) * deriv[n] for n in range(WEIGHT)), R.zero)
    delta_hb = sum((QQ((-1) ** n, factorial(n)) * deriv[n] for n in range(WEIGHT)), R.zero)
    deltas = (delta_h, delta_dv, delta_v, delta_hb)
    powers = [[R.one] for _ in deltas]
    for p, dlt in zip(powers, deltas, strict=True):
        for _ in range(F_ORDER):
            p.append(trunc(p[-1] * dlt))
    g = R.zero
    for a in alphas:
        term = Fs[a] * QQ(1, factorial(a[0]) * factorial(a[1]) * factorial(a[2]) * factorial(a[3]))
        for p, e in zip(powers, a, strict=True):
            term = trunc(term * p[e])
        g += term
    # - c^2 d B(d) r: d B(d) r = sum_n B_n / n! r^(n+1)
    g -= C**2 * sum((bern[n] / factorial(n) * deriv[n + 1] for n in range(WEIGHT - 1)), R.zero)
    terms: dict[tuple[int, ...], sp.Expr] = {}
    for monom, coeff in g.items():
        exps = monom[2:2 + WEIGHT]
        weight = sum((k + 1) * e for k, e in enumerate(exps))
        if weight != monom[0]:
            raise AssertionError(f"inconsistent weight of {exps}")
        rest_monom = (0, monom[1], *(0,) * WEIGHT, *monom[2 + WEIGHT:])
        terms[exps] = terms.get(exps, sp.Integer(0)) + R({rest_monom: coeff}).as_expr()
    return SteadyExpansion({k: sp.expand(v) for k, v in terms.items() if sp.expand(v) != 0})


_SOURCES = (Path(__file__), Path(__file__).parents[1] / "core" / "cache.py")


@lru_cache(maxsize=1)
def steady_expansion() -> SteadyExpansion:
    """The generic expansion (from the disk cache of :mod:`derive.core.cache` when it is there)."""
    return cached("law-steady-expansion", _SOURCES, SteadyExpansion, _expand)


def linear_coefficient(k: int) -> sp.Expr:
    """g_k: the coefficient of r^(k) in G (the steady linear operator sum_k g_k d^k)."""
    return steady_expansion().coefficient(*(int(i == k) for i in range(WEIGHT)))


def _derivative_table(expr: sp.Expr, variables, order: int) -> dict[tuple[int, ...], sp.Expr]:
    """{alpha: d^alpha expr} for |alpha| <= order, each from its predecessor (one sympy diff apiece)."""
    table = {(0,) * len(variables): expr}
    for total in range(1, order + 1):
        for alpha in product(range(total + 1), repeat=len(variables)):
            if sum(alpha) != total:
                continue
            k = next(i for i, a in enumerate(alpha) if a)
            parent = tuple(a - (i == k) for i, a in enumerate(alpha))
            table[alpha] = sp.diff(table[parent], variables[k])
    return table


@dataclass(frozen=True)
class Partials:
    """F's partial derivatives at the uniform flow (h0, 0, v0, h0), and the control's."""

    values: dict[tuple[int, int, int, int], mpmath.mpf]  # alpha -> F_alpha (alpha = 0: F itself)
    control: dict[tuple[int, int, int, int], mpmath.mpf]  # alpha -> d/dcontrol F_alpha, |alpha| <= 2


@lru_cache(maxsize=32)
def _compiled(F: sp.Expr, fixed: tuple, control: sp.Symbol):
    """(keys, f): F's derivative table to F_ORDER and d/dcontrol of it to order 2, lambdified once per law (the
    reduction and the scans along the neutral curve evaluate it at many points)."""
    from .variables import VARIABLES

    law = F.xreplace(dict(fixed))
    table = _derivative_table(law, VARIABLES, F_ORDER)
    ctable = _derivative_table(sp.diff(law, control), VARIABLES, 2)
    keys = [*table, *(("c", *a) for a in ctable)]
    return keys, sp.lambdify((*VARIABLES, control), list(table.values()) + list(ctable.values()), "mpmath")


def numeric_partials(F: sp.Expr, params: dict, control: sp.Symbol, h0, v0, control_value=None) -> Partials:
    """F_ijkl to order F_ORDER and d/dcontrol of those to order 2, at the current mpmath precision.

    Exact sympy derivatives of the concrete F (parameters other than the control substituted first), evaluated
    by one mpmath lambdify at (h0, 0, v0, h0) and the control's value (params' unless ``control_value``)."""
    fixed = tuple(sorted(((s, sp.sympify(val)) for s, val in params.items() if s != control), key=lambda t: t[0].name))
    keys, f = _compiled(F, fixed, control)
    value = params[control] if control_value is None else control_value
    numbers = f(mpmath.mpf(h0), mpmath.mpf(0), mpmath.mpf(v0), mpmath.mpf(h0), mpmath.mpf(value))
    out = {k: mpmath.mpf(sp.re(x)) if not isinstance(x, (mpmath.mpf, mpmath.mpc)) else mpmath.mpf(mpmath.re(x))
           for k, x in zip(keys, numbers, strict=True)}
    return Partials({k: v for k, v in out.items() if k[0] != "c"}, {k[1:]: v for k, v in out.items() if k[0] == "c"})


def evaluate(expr: sp.Expr, partials: dict, c_value) -> mpmath.mpf:
    """A generic coefficient at numeric F_ijkl and c (xreplace of the symbols, then mpmath)."""
    subs = {PARTIALS[a]: sp.Float(mpmath.nstr(v, mpmath.mp.dps + 5), mpmath.mp.dps + 5)
            for a, v in partials.items() if a in PARTIALS}
    subs[c] = sp.Float(mpmath.nstr(c_value, mpmath.mp.dps + 5), mpmath.mp.dps + 5)
    return mpmath.mpf(sp.N(expr.xreplace(subs), mpmath.mp.dps + 5))


def control_derivative(expr: sp.Expr, partials: Partials, c_value) -> mpmath.mpf:
    """d expr / d control at fixed c: the control directly and through the base speed V_e (dV_e/dcontrol = -F_c/F_v)."""
    fv = partials.values[(0, 0, 1, 0)]
    dve = -partials.control[(0, 0, 0, 0)] / fv
    total = mpmath.mpf(0)
    for a, sym in PARTIALS.items():
        if not expr.has(sym):
            continue
        up = (a[0], a[1], a[2] + 1, a[3])
        d_alpha = partials.control[a] + partials.values[up] * dve
        total += d_alpha * evaluate(sp.diff(expr, sym), partials.values, c_value)
    return total


def speed(values: dict) -> mpmath.mpf:
    """c0 = V_e'(h) = -(F_h + F_hb)/F_v: the long-wave (kinematic) speed in cars per unit time."""
    return -(values[(1, 0, 0, 0)] + values[(0, 0, 0, 1)]) / values[(0, 0, 1, 0)]


def equilibrium_derivatives(values: dict, order: int = F_ORDER) -> list[mpmath.mpf]:
    """[V_e, V_e', ..., V_e^(order)] at h0 by implicit differentiation of F(h, 0, V_e(h), h) = 0.

    With V_e(h0 + s) = v0 + sum e_n s^n the s^n coefficient of F's Taylor series is F_v e_n + (lower e), solved in turn."""
    fv = values[(0, 0, 1, 0)]
    e = [mpmath.mpf(0)] * (order + 1)

    def series_coefficient(n: int) -> mpmath.mpf:
        dv_series = [mpmath.mpf(0), *e[1:n + 1]]
        # powers of s (from h and h_back) and of the speed series, truncated at s^n
        total = mpmath.mpf(0)
        for (i, j, k, back), val in values.items():
            if j or i + k + back == 0 or i + k + back > order:
                continue
            power = [mpmath.mpf(0)] * (n + 1)
            power[0] = mpmath.mpf(1)
            for _ in range(k):
                power = [sum(power[m] * dv_series[t - m] for m in range(t + 1)) for t in range(n + 1)]
            shift = i + back
            if shift <= n:
                total += val / (factorial(i) * factorial(k) * factorial(back)) * power[n - shift]
        return total

    for n in range(1, order + 1):
        e[n] = -series_coefficient(n) / fv
    return [e[n] * factorial(n) for n in range(order + 1)]
