"""The critical point: h_c where the drift speed c0(h) is stationary, on the neutral curve.

Traffic family (section 3.2): c0 = (UV)', so h_c is a root of (UV)'' and a_c = a_n(h_c).
Granular family (section 4): c0 = U~', so h_c is a root of U~'' and T_c = T_n(h_c).

Roots are always found numerically (sign changes of c0' on the model's h_range, refined by
mpmath to the working precision); a closed form is attached to a numeric root when c0' is
a rational function of a single atom (h itself, or tanh/exp/... of a linear function of h)
whose numerator has degree <= 4, and the closed form agrees with the numeric root. This
route is deterministic: the generated output never depends on machine speed.

Physical rule. Traffic: a root qualifies when c0 > 0 (jams travel backwards against the
flow, the KdV/MKdV reduction needs a drift), D_h > 0 and a_n > 0 (a neutral curve exists
there), and (UV)''' < 0 (so that the cubic term of eq. steady has the sign of the
kink-forming MKdV, with real plateaus r = +-eps*A). Granular: c0 = U~' > 0, phi'' > 0 (so
that T_n = U~'^2/phi'' > 0) and U~''' < 0 (c0 has its maximum there: the inflection of a
sigmoidal optimal velocity). In both families exactly one root must qualify.
"""

from __future__ import annotations

from dataclasses import dataclass

import mpmath
import numpy as np
import sympy as sp

from .errors import ModelError
from .generic import vanishes_identically
from .model import H, Model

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


def drift_speed(model: Model) -> tuple[sp.Expr, str]:
    """c0(h) of the model's family and the name of the model function it comes from."""
    if model.family == "traffic":
        return sp.diff(model.functions["U"] * model.functions["V"], H), "U*V"
    return sp.diff(model.functions["U"], H), "U"


def find_critical_point(model: Model) -> CriticalPoint:
    """Locate the unique physical root of c0' (see the module docstring for the rule)."""
    drift, fname = drift_speed(model)
    second = sp.diff(drift, H)
    label = "(UV)''" if model.family == "traffic" else "U''"
    if vanishes_identically(second, model.h_range):
        raise ModelError(model.source, fname, f"{label} vanishes identically: there is no isolated critical point")
    roots = _numeric_roots(model, second, fname, label)
    if not roots:
        lo, hi = model.h_c_bracket or model.h_range
        raise ModelError(model.source, fname, f"no critical point: {label} has no root in [{lo}, {hi}]")
    judge = _judge_traffic if model.family == "traffic" else _judge_granular
    candidates = tuple(judge(model, r) for r in roots)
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
    _check_monotonic(model, chosen.h)
    base = model.functions["U"] * model.functions["V"] if model.family == "traffic" else model.functions["U"]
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


def _at(expr: sp.Expr, h0: mpmath.mpf) -> mpmath.mpf:
    return mpmath.mpf(sp.lambdify(H, expr, "mpmath")(h0))


def _third_derivative_failures(third: mpmath.mpf, label: str) -> list[str]:
    if abs(third) < mpmath.mpf(10) ** (-mpmath.mp.dps // 2):
        return [f"{label} = 0 (degenerate critical point: no cubic nonlinearity)"]
    return [] if third < 0 else [f"{label} = {mpmath.nstr(third, 6)} is not < 0"]


def _judge_traffic(model: Model, h0: mpmath.mpf) -> Candidate:
    U, V = model.functions["U"], model.functions["V"]
    uv = U * V
    c0 = _at(sp.diff(uv, H), h0)
    hirota = _at(sp.diff(U, H) * V - U * sp.diff(V, H), h0)
    third = _at(sp.diff(uv, H, 3), h0)
    a_n = 2 * c0**2 / hirota if hirota != 0 else mpmath.inf
    failures = []
    du, dv = _at(sp.diff(U, H), h0), _at(sp.diff(V, H), h0)
    if not du > 0:
        failures.append(f"U is not increasing (U' = {mpmath.nstr(du, 6)})")
    if dv > 0:
        failures.append(f"V is increasing (V' = {mpmath.nstr(dv, 6)})")
    if not c0 > 0:
        failures.append(f"c0 = (UV)' = {mpmath.nstr(c0, 6)} is not > 0")
    if not hirota > 0:
        failures.append(f"D_h = U'V - UV' = {mpmath.nstr(hirota, 6)} is not > 0")
    elif not a_n > 0:
        failures.append(f"a_n = {mpmath.nstr(a_n, 6)} is not > 0")
    failures += _third_derivative_failures(third, "(UV)'''")
    return Candidate(h0, c0, {"D_h": hirota, "(UV)'''": third}, tuple(failures))


def _judge_granular(model: Model, h0: mpmath.mpf) -> Candidate:
    U, phi = model.functions["U"], model.functions["phi"]
    c0 = _at(sp.diff(U, H), h0)
    phi2 = _at(sp.diff(phi, H, 2), h0)
    third = _at(sp.diff(U, H, 3), h0)
    failures = []
    if not c0 > 0:
        failures.append(f"c0 = U' = {mpmath.nstr(c0, 6)} is not > 0 (U must increase)")
    if not phi2 > 0:
        failures.append(f"phi'' = {mpmath.nstr(phi2, 6)} is not > 0 (no positive neutral temperature T_n = U'^2/phi'')")
    failures += _third_derivative_failures(third, "U'''")
    return Candidate(h0, c0, {"phi''": phi2, "U'''": third}, tuple(failures))


def _check_monotonic(model: Model, h0: mpmath.mpf, width: float = 0.25) -> None:
    """Near h_c U must increase and, traffic, V must not increase (section 2); granular, phi'' > 0."""
    if model.family == "traffic":
        other, expr, what = "V", sp.diff(model.functions["V"], H), "increasing"
        bad = lambda x: x > 0  # noqa: E731
    else:
        other, expr, what = "phi", sp.diff(model.functions["phi"], H, 2), "not convex"
        bad = lambda x: not x > 0  # noqa: E731
    du = sp.lambdify(H, sp.diff(model.functions["U"], H), "mpmath")
    dother = sp.lambdify(H, expr, "mpmath")
    where = f"near h_c = {mpmath.nstr(h0, 8)}"
    for x in mpmath.linspace(h0 - width, h0 + width, 11):
        if x <= 0:
            continue
        if not du(x) > 0:
            raise ModelError(model.source, "U", f"not increasing {where}: U'({mpmath.nstr(x, 6)}) = {mpmath.nstr(du(x), 6)}")
        if bad(dother(x)):
            deriv = "V'" if other == "V" else "phi''"
            raise ModelError(model.source, other, f"{what} {where}: {deriv}({mpmath.nstr(x, 6)}) = {mpmath.nstr(dother(x), 6)}")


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
