"""F near the uniform flow of the critical point: each non-smooth function replaced by its branch there.

The weakly nonlinear reduction (:mod:`derive.law.reduction`) expands F in Taylor series about the uniform flow
(h = h_c, dv = 0, v = v_c, h_back = h_c) at the critical control. A law built with Max, Min, Abs, Heaviside, sign,
floor, ceiling or Piecewise is smooth there when none of their switches sits at that state (an OV function
clipped at zero speed, U = Max(0, tanh(h - 2) + tanh 1), switches at h = 1, far from h_c = 2): F then equals, in a
neighbourhood of the state, the expression with each such function replaced by its active branch, and the
expansion of that expression is F's (the traffic family treats its U and V the same way). A switch at the state
itself (the GFM's braking term Heaviside(-dv) at dv = 0; a kink of V_e at h_c; dv |dv|, whose second derivative
jumps at dv = 0) leaves F without the derivatives the reduction needs, and :func:`local_branch` says which.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

#: functions that make a law non-smooth where their switch lies
NON_SMOOTH = (sp.Heaviside, sp.Abs, sp.Max, sp.Min, sp.Piecewise, sp.sign, sp.floor, sp.ceiling, sp.Mod, sp.frac)
#: a switch closer than this (relative to the size of its argument's terms) to the state counts as at it: the
#: critical point is known to ~30 digits, and a smooth neighbourhood this small holds no weakly nonlinear wave
SWITCH_RTOL = 1e-12


@dataclass(frozen=True)
class LocalBranch:
    """``expr``: F with every non-smooth function replaced by its branch at the state (None where one switches there);
    ``at_state``: the functions that switch at the state (why there is no reduction); ``replaced``: the names of those
    that were replaced (smooth there)."""

    expr: sp.Expr | None
    at_state: tuple[str, ...]
    replaced: tuple[str, ...]


class _NotReal(Exception):
    """An argument that is not a finite real number at the state (F is not defined there as written)."""


def _value(expr: sp.Expr, at: dict, dps: int) -> float:
    try:
        z = complex(sp.N(sp.sympify(expr).xreplace(at), dps))
    except (TypeError, ValueError) as exc:  # a symbol without a value, zoo
        raise _NotReal(str(expr)) from exc
    if not (np.isfinite(z.real) and abs(z.imag) <= SWITCH_RTOL * max(1.0, abs(z.real))):
        raise _NotReal(str(expr))
    return z.real


def _scale(expr: sp.Expr, at: dict, dps: int) -> float:
    """The size of an argument's terms at the state (a difference of two large terms is small only relative to them)."""
    return max([1.0, *(abs(_value(t, at, dps)) for t in sp.Add.make_args(sp.expand(expr)))])


def _near(expr: sp.Expr, at: dict, dps: int) -> bool:
    return abs(_value(expr, at, dps)) <= SWITCH_RTOL * _scale(expr, at, dps)


def _branch(f: sp.Expr, at: dict, dps: int) -> sp.Expr | None:
    """f's active branch at the state, or None where f switches there."""
    if isinstance(f, (sp.Max, sp.Min)):
        pick = max if isinstance(f, sp.Max) else min
        values = {arg: _value(arg, at, dps) for arg in f.args}
        best = pick(values, key=values.get)
        if any(_near(arg - best, at, dps) for arg in f.args if arg != best):
            return None
        return best
    if isinstance(f, sp.Piecewise):
        for expr, cond in f.args:
            holds = _condition(cond, at, dps)
            if holds is None:
                return None
            if holds:
                return expr
        return None  # no piece holds: F undefined at the state
    if isinstance(f, (sp.Mod, sp.frac)):  # x - m floor(x / m): the floor's branch
        x, m = (f.args[0], f.args[1]) if isinstance(f, sp.Mod) else (f.args[0], sp.Integer(1))
        whole = _branch(sp.floor(x / m), at, dps)
        return None if whole is None else x - m * whole
    x = f.args[0]
    if _near(x, at, dps) and not isinstance(f, (sp.floor, sp.ceiling)):
        return None
    x0 = _value(x, at, dps)
    if isinstance(f, sp.Abs):
        return x if x0 > 0 else -x
    if isinstance(f, sp.sign):
        return sp.Integer(1 if x0 > 0 else -1)
    if isinstance(f, sp.Heaviside):
        return sp.Integer(1 if x0 > 0 else 0)
    whole = sp.floor(sp.N(x.xreplace(at), dps))
    if _near(x - whole, at, dps) or _near(x - whole - 1, at, dps):
        return None
    return sp.Integer(whole if isinstance(f, sp.floor) else whole + 1)


def _condition(cond, at: dict, dps: int) -> bool | None:
    """A Piecewise condition's truth value near the state, or None where it may change there: the relations at the
    state (within SWITCH_RTOL) are tried both ways, the others take their value (And/Or of relations on any variable)."""
    if cond in (sp.true, sp.false):
        return bool(cond)
    relations = cond.atoms(sp.core.relational.Relational)
    near = [r for r in relations if _near(r.lhs - r.rhs, at, dps)]
    fixed = cond.xreplace({r: sp.true if bool(r.xreplace(at)) else sp.false for r in relations if r not in near})
    outcomes = set()
    for k in range(2 ** len(near)):
        value = fixed.xreplace({r: sp.true if k >> i & 1 else sp.false for i, r in enumerate(near)})
        outcomes.add(bool(value))
    return outcomes.pop() if len(outcomes) == 1 else None


def local_branch(F: sp.Expr, at: dict, dps: int = 30) -> LocalBranch:
    """F near the state ``at`` (a number for every symbol of F), innermost non-smooth function first."""
    at = {k: v if isinstance(v, sp.Basic) else sp.Float(str(v), dps) for k, v in at.items()}
    expr, replaced = F, []
    while True:
        inner = sorted((f for f in expr.atoms(*NON_SMOOTH) if not any(a.atoms(*NON_SMOOTH) for a in f.args)),
                       key=sp.default_sort_key)
        if not inner:
            return LocalBranch(expr, (), tuple(sorted(set(replaced))))
        swap = {}
        for f in inner:
            try:
                swap[f] = _branch(f, at, dps)
            except _NotReal:  # an argument complex, nan or unbound at the state: no branch to take
                swap[f] = None
        at_state = tuple(str(f) for f, branch in swap.items() if branch is None)
        if at_state:
            return LocalBranch(None, at_state, tuple(sorted(set(replaced))))
        replaced += [type(f).__name__ for f in inner]
        expr = expr.xreplace(swap)
