"""The KdV equation along a law's neutral curve, and the points where its quadratic coefficient vanishes.

On the neutral curve (the long-wave diffusion g1 of :mod:`derive.law.series` vanishes, Wilson & Ward's criterion
for laws without h_back) the reduced equation is KdV, r_t = c0 r_n + D r_nnn + Q (r^2)_n, with Q = V_e''/2
(:func:`derive.law.reduction.kdv_coefficients`). The mKdV applies only where Q = 0 on the curve
(:func:`quadratic_zeros`); for OV-type laws this is the inflection of V_e, which is also the curve's extremum.

This module follows the curve with its own mpmath numerics (a bracketed root of F(h, 0, v, h) = 0 for V_e, a
scanned and bracketed root of g1 for the control's neutral value): slow but generic, the reference for the
compiled kernels of the generated module.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import pairwise

import mpmath
import sympy as sp

from . import series
from .variables import VARIABLES

#: Doublings of the trial speed before a law is declared without a positive equilibrium.
MAX_DOUBLINGS = 200


def _fail(func: str, what: str) -> ValueError:
    return ValueError(f"{func}: {what}")


def _fixed(params: dict, control: sp.Symbol) -> tuple:
    return tuple(sorted(((s, sp.sympify(v)) for s, v in params.items() if s != control), key=lambda t: t[0].name))


@lru_cache(maxsize=32)
def _first_order(F: sp.Expr, fixed: tuple, control: sp.Symbol):
    """mpmath functions of (h, dv, v, h_back, control): F itself and g1 (first-order partials only)."""
    law = F.xreplace(dict(fixed))
    g1 = series.linear_coefficient(1)
    order1 = {a: s for a, s in series.PARTIALS.items() if sum(a) == 1}
    if g1.free_symbols - set(order1.values()) - {series.c}:
        raise AssertionError("g1 involves partials of order > 1")
    grads = {a: sp.diff(law, VARIABLES[a.index(1)]) for a in order1}
    c0 = -(grads[(1, 0, 0, 0)] + grads[(0, 0, 0, 1)]) / grads[(0, 0, 1, 0)]
    g1_law = g1.xreplace({order1[a]: grads[a] for a in order1}).xreplace({series.c: c0})
    args = (*VARIABLES, control)
    return sp.lambdify(args, law, "mpmath"), sp.lambdify(args, g1_law, "mpmath"), sp.lambdify(args, c0, "mpmath")


def _control(params: dict, control: sp.Symbol | None, func: str) -> sp.Symbol:
    if control is None:
        if not params:
            raise _fail(func, "params is empty: expected the control parameter with a default")
        control = next(iter(params))
    if control not in params:
        raise _fail(func, f"control {control} is not in params")
    return control


def equilibrium_speed(F: sp.Expr, params: dict, h0, *, control: sp.Symbol | None = None, control_value=None,
                      dps: int = 30) -> mpmath.mpf:
    """V_e(h0): the root v > 0 of F(h0, 0, v, h0) = 0 (bracketed from v = 0 up by doubling, then Anderson-Bjorck).

    ValueError (one line) where F(h0, 0, 0, h0) <= 0 (no positive equilibrium) or F stays > 0 (none bounded)."""
    control = _control(params, control, "equilibrium_speed")
    f, _, _ = _first_order(F, _fixed(params, control), control)
    with mpmath.workdps(dps + 10):
        h0 = mpmath.mpf(h0)
        cv = mpmath.mpf(params[control] if control_value is None else control_value)

        def g(v):
            return mpmath.re(f(h0, 0, v, h0, cv))

        if not g(mpmath.mpf(0)) > 0:
            raise _fail("equilibrium_speed", f"F(h, 0, 0, h) = {mpmath.nstr(g(mpmath.mpf(0)), 5)} <= 0 at h = "
                                             f"{mpmath.nstr(h0, 10)}: expected a positive equilibrium speed")
        hi = mpmath.mpf(1)
        for _ in range(MAX_DOUBLINGS):
            if g(hi) < 0:
                break
            hi *= 2
        else:
            raise _fail("equilibrium_speed", f"F(h, 0, v, h) > 0 for every v up to {mpmath.nstr(hi, 5)} at h = "
                                             f"{mpmath.nstr(h0, 10)}: expected a bounded equilibrium speed")
        lo = hi / 2 if hi > 1 else mpmath.mpf(0)
        root = mpmath.findroot(g, (lo, hi), solver="anderson")
    return +root


def _bracketed_roots(fn, grid, values) -> list:
    """Roots of fn between consecutive scan points of opposite sign (values None: no value there, skipped)."""
    roots = []
    for (x0, y0), (x1, y1) in pairwise(zip(grid, values, strict=True)):
        if y0 is None or y1 is None:
            continue
        if y0 == 0:
            roots.append(x0)
        elif y0 * y1 < 0:
            roots.append(mpmath.findroot(fn, (x0, x1), solver="anderson"))
    return roots


def neutral_value(F: sp.Expr, params: dict, h0, *, control: sp.Symbol | None = None, dps: int = 30,
                  span: float = 1e3, samples: int = 61):
    """The control's value on the neutral curve at headway h0 (g1 = 0), or None where there is none in
    [default/span, default*span] (scanned geometrically at ``samples`` points; of several, the nearest the default)."""
    control = _control(params, control, "neutral_value")
    fixed = _fixed(params, control)
    _, g1, _ = _first_order(F, fixed, control)
    default = mpmath.mpf(params[control])
    if not default > 0:
        raise _fail("neutral_value", f"the control {control}'s default {default} is not > 0: expected a positive scale")
    with mpmath.workdps(dps + 10):
        h0 = mpmath.mpf(h0)

        def diffusion(cv):
            v0 = equilibrium_speed(F, params, h0, control=control, control_value=cv, dps=dps + 10)
            return mpmath.re(g1(h0, 0, v0, h0, cv))

        grid = [default * mpmath.mpf(span) ** (2 * mpmath.mpf(i) / (samples - 1) - 1) for i in range(samples)]
        values = [diffusion(x) for x in grid]
        roots = _bracketed_roots(diffusion, grid, values)
        if not roots:
            return None
        best = min(roots, key=lambda x: abs(mpmath.log(x / default)))
    return +best


def neutral_point(F: sp.Expr, params: dict, h0, *, control: sp.Symbol | None = None, dps: int = 30):
    """(control_n, v0, params at control_n) at headway h0, or None off the curve's range."""
    control = _control(params, control, "neutral_point")
    cv = neutral_value(F, params, h0, control=control, dps=dps)
    if cv is None:
        return None
    at = {**params, control: cv}
    return cv, equilibrium_speed(F, at, h0, control=control, dps=dps), at


def kdv_along(F: sp.Expr, params: dict, headways, *, control: sp.Symbol | None = None, dps: int = 30) -> list[dict]:
    """The KdV coefficients at each headway on the neutral curve: dicts of h, control, v and
    :func:`derive.law.reduction.kdv_coefficients`' keys (only h and control = None where the curve has no point)."""
    from .reduction import kdv_coefficients

    control = _control(params, control, "kdv_along")
    out = []
    for h0 in headways:
        point = neutral_point(F, params, h0, control=control, dps=dps)
        if point is None:
            out.append({"h": mpmath.mpf(h0), "control": None})
            continue
        cv, v0, at = point
        out.append({"h": mpmath.mpf(h0), "control": cv, "v": v0,
                    **kdv_coefficients(F, at, h0, v0, dps=dps, control=control)})
    return out


def quadratic(F: sp.Expr, params: dict, h0, *, control: sp.Symbol | None = None, dps: int = 30):
    """V_e''(h0)/2 at the control's neutral value there (the KdV quadratic coefficient), or None off the curve."""
    control = _control(params, control, "quadratic")
    point = neutral_point(F, params, h0, control=control, dps=dps)
    if point is None:
        return None
    _, v0, at = point
    with mpmath.workdps(dps + 10):
        values = series.numeric_partials(F, at, control, h0, v0).values
        return series.equilibrium_derivatives(values, 2)[2] / 2


def quadratic_zeros(F: sp.Expr, params: dict, h_lo, h_hi, *, control: sp.Symbol | None = None, dps: int = 30,
                    samples: int = 48) -> list[dict]:
    """The headways in [h_lo, h_hi] where the KdV quadratic coefficient V_e''/2 vanishes on the neutral curve:
    sign changes on a uniform scan of ``samples`` points, refined by a bracketed root. Each as a dict of h,
    control (neutral value), v (V_e)."""
    control = _control(params, control, "quadratic_zeros")
    if not h_lo < h_hi:
        raise _fail("quadratic_zeros", f"h_lo = {h_lo} is not below h_hi = {h_hi}: expected an interval")
    with mpmath.workdps(dps + 10):
        grid = mpmath.linspace(mpmath.mpf(h_lo), mpmath.mpf(h_hi), samples)
        values = [quadratic(F, params, x, control=control, dps=dps) for x in grid]

        def q(x):
            y = quadratic(F, params, x, control=control, dps=dps)
            if y is None:
                raise _fail("quadratic_zeros", f"the neutral curve ends inside the bracket near h = {mpmath.nstr(x, 8)}")
            return y

        roots = _bracketed_roots(q, grid, values)
        out = []
        for x in roots:
            cv, v0, _ = neutral_point(F, params, x, control=control, dps=dps)
            out.append({"h": +x, "control": cv, "v": v0})
    return [{k: +val for k, val in d.items()} for d in out]
