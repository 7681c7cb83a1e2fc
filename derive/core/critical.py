"""The critical point: h_c where the drift speed c0(h) is stationary, on the neutral curve.

Both families locate it the same way; a family contributes a :class:`CriticalRule`: the
function whose first derivative is the drift speed (traffic U V, so c0 = (UV)' and h_c is a
root of (UV)'' with a_c = a_n(h_c), section 3.2; granular U~, so h_c is a root of U~'' with
T_c = T_n(h_c), section 4) and its physical conditions on a root.

Roots are always found numerically (sign changes of c0' on the model's h_range, refined by
mpmath to the working precision); a closed form is attached to a numeric root when c0' is
a rational function of a single atom (h itself, or tanh/exp/... of a linear function of h)
whose numerator has degree <= 4, and the closed form agrees with the numeric root. This
route is deterministic: the generated output never depends on machine speed. Exactly one
root must satisfy the family's rule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mpmath
import numpy as np
import sympy as sp

from ..errors import ModelError
from ..model import H, Model
from .symbols import vanishes_identically

_INVERSES = {sp.tanh: sp.atanh, sp.exp: sp.log, sp.sinh: sp.asinh, sp.atan: sp.tan, sp.log: sp.exp}
_SCAN_POINTS = 4001


@dataclass(frozen=True)
class Candidate:
    """One root of c0' and how it fares under the physical rule."""

    h: mpmath.mpf
    c0: mpmath.mpf
    values: dict[str, mpmath.mpf]  # the other quantities the rule looks at, by their report label
    failures: tuple[str, ...]


@dataclass(frozen=True)
class CriticalPoint:
    h_c: mpmath.mpf
    closed_form: sp.Expr | None  # exact h_c when one was found and verified
    candidates: tuple[Candidate, ...]
    residual: mpmath.mpf  # |c0'(h_c)|, evaluated independently by mpmath.diff
    label: str  # what c0' is in this family: "(UV)''" or "U''"


@dataclass(frozen=True)
class CriticalRule:
    """A family's part of the critical-point search (see the module docstring)."""

    function: str  # the model function named in messages: "U*V" or "U"
    label: str  # c0' as printed: "(UV)''" or "U''"
    base: Callable[[Model], sp.Expr]  # the function whose first derivative is c0
    judge: Callable[[Model, mpmath.mpf], Candidate]  # the physical rule at one root
    check_near: Callable[[Model, mpmath.mpf], None]  # raises ModelError if the functions misbehave near h_c


def find_critical_point(model: Model, rule: CriticalRule) -> CriticalPoint:
    """Locate the unique root of c0' that satisfies the family's rule."""
    fname, label = rule.function, rule.label
    base = rule.base(model)
    second = sp.diff(base, H, 2)
    if vanishes_identically(second, model.h_range):
        raise ModelError(model.source, fname, f"{label} vanishes identically: there is no isolated critical point")
    roots = _numeric_roots(model, second, fname, label)
    if not roots:
        lo, hi = model.h_c_bracket or model.h_range
        raise ModelError(model.source, fname, f"no critical point: {label} has no root in [{lo}, {hi}]")
    candidates = tuple(rule.judge(model, r) for r in roots)
    good = [c for c in candidates if not c.failures]
    if not good:
        why = "; ".join(f"h = {mpmath.nstr(c.h, 8)}: {', '.join(c.failures)}" for c in candidates)
        raise ModelError(model.source, fname, f"no root of {label} is a physical critical point ({why})")
    if len(good) > 1:
        where = ", ".join(mpmath.nstr(c.h, 8) for c in good)
        raise ModelError(
            model.source,
            fname,
            f"several roots of {label} qualify as the critical point (h = {where}); set h_c_bracket in the model to choose one",
        )
    chosen = good[0]
    rule.check_near(model, chosen.h)
    residual = abs(mpmath.diff(sp.lambdify(H, base, "mpmath"), chosen.h, 2))  # independent of sympy's diff
    return CriticalPoint(chosen.h, _closed_form(second, chosen.h), candidates, residual, label)


def _numeric_roots(model: Model, second: sp.Expr, fname: str, label: str) -> list[mpmath.mpf]:
    f_mp = sp.lambdify(H, second, "mpmath")
    if model.h_c_guess is not None:
        try:
            return [mpmath.findroot(f_mp, mpmath.mpf(model.h_c_guess))]
        except (ValueError, ZeroDivisionError):
            raise ModelError(model.source, "h_c_guess", f"no root of {label} found from the guess {model.h_c_guess}") from None
    lo, hi = model.h_c_bracket or model.h_range
    f_np = sp.lambdify(H, second, "numpy")
    grid = np.linspace(lo, hi, _SCAN_POINTS)
    with np.errstate(all="ignore"):
        values = np.broadcast_to(np.asarray(f_np(grid), dtype=complex), grid.shape)
    if np.any(np.abs(values.imag) > 1e-12 * (1 + np.abs(values.real))):
        raise ModelError(model.source, fname, "is complex on the headway range: the model's functions must be real")
    values = values.real
    roots = []
    for i in range(len(grid) - 1):
        y0, y1 = values[i], values[i + 1]
        if not (np.isfinite(y0) and np.isfinite(y1)):
            continue
        if y0 == 0:
            roots.append(mpmath.mpf(grid[i]))
        elif y0 * y1 < 0:
            roots.append(_refine(f_mp, mpmath.mpf(grid[i]), mpmath.mpf(grid[i + 1])))
    return roots


def _refine(f, lo: mpmath.mpf, hi: mpmath.mpf) -> mpmath.mpf:
    """A bracketed root to working precision; bisection when Anderson's method stalls
    (at a multiple root, which the physical rule then rejects as degenerate)."""
    try:
        return mpmath.findroot(f, (lo, hi), solver="anderson")
    except (ValueError, ZeroDivisionError):
        return mpmath.findroot(f, (lo, hi), solver="bisect", verify=False)


def value_at(expr: sp.Expr, h0: mpmath.mpf) -> mpmath.mpf:
    """An expression of h evaluated at h0 in the current mpmath precision."""
    return mpmath.mpf(sp.lambdify(H, expr, "mpmath")(h0))


def third_derivative_failures(third: mpmath.mpf, label: str) -> list[str]:
    """The rule shared by both families: c0'' < 0 at h_c (the cubic term forms kinks), and not degenerate."""
    if abs(third) < mpmath.mpf(10) ** (-mpmath.mp.dps // 2):
        return [f"{label} = 0 (degenerate critical point: no cubic nonlinearity)"]
    return [] if third < 0 else [f"{label} = {mpmath.nstr(third, 6)} is not < 0"]


def check_near(model: Model, h0: mpmath.mpf, conditions, width: float = 0.25) -> None:
    """Raise ModelError unless every condition holds at 11 points of [h0 - width, h0 + width].

    conditions: (function name, expression of h, predicate that is True when bad, what is
    wrong, label of the expression), e.g. ("U", U', not > 0, "not increasing", "U'")."""
    where = f"near h_c = {mpmath.nstr(h0, 8)}"
    checks = [(name, sp.lambdify(H, expr, "mpmath"), bad, what, lab) for name, expr, bad, what, lab in conditions]
    for x in mpmath.linspace(h0 - width, h0 + width, 11):
        if x <= 0:
            continue
        for name, f, bad, what, lab in checks:
            value = f(x)
            if bad(value):
                raise ModelError(model.source, name, f"{what} {where}: {lab}({mpmath.nstr(x, 6)}) = {mpmath.nstr(value, 6)}")


def _closed_form(second: sp.Expr, h_numeric: mpmath.mpf) -> sp.Expr | None:
    """An exact root of c0' that equals h_numeric, when a polynomial route gives one."""
    atoms = {f for f in second.atoms(sp.Function) if f.has(H)}
    if not atoms:
        atom = H
    elif len(atoms) == 1:
        atom = atoms.pop()
        if type(atom) not in _INVERSES or not sp.Poly(atom.args[0], H).degree() == 1:
            return None
    else:
        return None
    t = sp.Dummy("t")
    in_t = sp.together(second.subs(atom, t))
    if in_t.has(H):
        return None
    numerator = sp.numer(in_t)
    try:
        poly = sp.Poly(numerator, t)
    except sp.PolynomialError:
        return None
    if poly.degree() > 4:
        return None
    for t0 in sp.roots(poly, filter="R"):
        if atom == H:
            h_exact = t0
        else:
            p, q = sp.Poly(atom.args[0], H).all_coeffs()
            h_exact = (_INVERSES[type(atom)](t0) - q) / p
        h_exact = sp.simplify(h_exact)
        value = h_exact.evalf(mpmath.mp.dps + 5)
        if value.is_real and abs(mpmath.mpf(str(value)) - h_numeric) < mpmath.mpf(10) ** (5 - mpmath.mp.dps):
            return h_exact
    return None
