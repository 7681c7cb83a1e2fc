"""The equilibrium speed V_e(h) of a law: F(h, 0, V_e, h) = 0, checked unique, positive and increasing.

G(h, v) = F(h, 0, v, h) is the acceleration of a car in uniform flow at headway h and speed v.
V_e is sought on the model's own scales: a headway grid (:mod:`derive.core.scan`, or the model's
``h_range``) times a speed grid of 100 points per decade over [1e-8, 1e8] (plus the structural
points of G in v). At each headway the sign changes of G in v > 0 are its positive equilibria. The
free-flow branch is the interval of headways, reaching to the largest ones, with exactly one
positive equilibrium: headways below it (a car standing, IDM's h < l + s0; gaps that are negative)
are outside the law's domain. Refused: no positive equilibrium at any headway, several at one
headway of the branch, and V_e decreasing on it (V_e' = -(F_h + F_hb) / F_v < 0 beyond rounding).

V_e is a closed form where G is linear in v (sympy's solve, a unique root: every OV-type law and the
U, V form); otherwise it is evaluated by a bracketed root at the working precision (and, in the
generated module, by a safeguarded Newton kernel), and its derivatives come from implicit
differentiation: V_e' = -G_h / G_v, V_e^(k+1) = d/dh V_e^(k) + V_e' d/dv V_e^(k).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mpmath
import numpy as np
import sympy as sp

from ..core import identity
from ..core.scan import scan_grid
from ..errors import ModelError
from ..model import H
from .variables import derivative, dv, h, h_back, v

_V_GRID = np.geomspace(1e-8, 1e8, 1601)
_ORDER = 3  # the derivatives of V_e the theory uses (V_e''' at h_c; the reduction takes its own from F)
#: V_e may dip by up to this fraction of the speed it falls from: a U, V model with V decreasing (gov_exp_back's
#: U V = (tanh(h - 2) + tanh 2)(1 + e^-h / 2) falls by 0.1 % beyond h = 5.4) is the paper's kind of model; a law whose
#: equilibrium speed falls materially with the headway is not a car-following law
FALL_RTOL = 1e-2


@dataclass(frozen=True)
class Equilibrium:
    """V_e of a law at its parameter values (symbols of the parameters kept in the expressions)."""

    G: sp.Expr  # F(h, 0, v, h), in h, v and the parameters
    closed_form: sp.Expr | None  # V_e(h) in h and the parameters, where G is linear in v
    derivatives: tuple[sp.Expr, ...]  # V_e', V_e'', ... as expressions of h and v (v = V_e(h))
    domain: tuple[float, float]  # the free-flow branch (headways), on the grid
    grid: np.ndarray  # headways of the branch (the scan grid's points in it)
    speeds: np.ndarray  # V_e on those headways (double, from the brackets)
    values: dict  # {parameter symbol: value}
    slopes: np.ndarray  # V_e' on those headways (double; nan where it is not finite)
    fall: str = ""  # where V_e dips (within FALL_RTOL of the speed it falls from), for the report

    @cached_property
    def _numeric(self):
        """G(h, v), the closed form V_e(h) and V_e^(k)(h, v), lambdified for mpmath at the parameter values."""
        closed = None if self.closed_form is None else sp.lambdify(h, self.closed_form.xreplace(self.values), "mpmath")
        return sp.lambdify((h, v), self.G.xreplace(self.values), "mpmath"), closed

    def speed(self, x) -> mpmath.mpf:
        """V_e(x) at the working precision (closed form, or a bracketed root of G)."""
        g, closed = self._numeric
        x = mpmath.mpf(x)
        if closed is not None:
            return mpmath.mpf(closed(x))
        guess = mpmath.mpf(float(np.interp(float(x), self.grid, self.speeds)))
        lo, hi = _bracket(lambda y: g(x, y), guess)
        return mpmath.findroot(lambda y: g(x, y), (lo, hi), solver="anderson")

    def derivative(self, k: int, x) -> mpmath.mpf:
        """V_e^(k)(x), k >= 1, from the implicit derivatives at (x, V_e(x))."""
        return mpmath.mpf(self._derivative(k)(mpmath.mpf(x), self.speed(x)))

    def _derivative(self, k: int):
        """V_e^(k)(h, v) lambdified for mpmath at the parameter values (on first use: the expressions grow fast)."""
        cache = self.__dict__.setdefault("_derivative_cache", {})
        if k not in cache:
            cache[k] = sp.lambdify((h, v), self.derivatives[k - 1].xreplace(self.values), "mpmath", cse=True)
        return cache[k]


def _bracket(g, guess: mpmath.mpf) -> tuple[mpmath.mpf, mpmath.mpf]:
    """A sign change of g around a double-precision estimate of its root."""
    step = max(abs(guess) * mpmath.mpf("1e-6"), mpmath.mpf("1e-12"))
    for _ in range(60):
        lo, hi = max(guess - step, mpmath.mpf(0)), guess + step
        if mpmath.sign(g(lo)) != mpmath.sign(g(hi)):
            return lo, hi
        step *= 4
    raise ArithmeticError("no sign change of G near the equilibrium estimate")


def uniform_acceleration(F: sp.Expr) -> sp.Expr:
    """G(h, v) = F(h, 0, v, h): F in uniform flow (Heaviside(0) = 1/2 for a non-smooth law; its value is 0 there)."""
    return F.subs({dv: 0}).subs({h_back: h})


def reduced(G: sp.Expr) -> sp.Expr:
    """G without its factors free of h and v (a positive scale such as the IDM's a or the GFM's 1/tau):
    the same roots, and V_e then visibly independent of such a parameter."""
    num = identity.in_atoms(lambda e: sp.numer(sp.together(e)), G)
    # an exponential factor never vanishes: exp(-v/10) kept would underflow to 0 at large v, a false root
    kept = [f for f in sp.Mul.make_args(sp.factor_terms(num))
            if (f.has(h) or f.has(v) or f.is_number) and not isinstance(f, sp.exp)]
    return sp.Mul(*kept) if kept else num


def implicit_derivatives(G: sp.Expr, order: int = _ORDER) -> tuple[sp.Expr, ...]:
    """V_e', ..., V_e^(order) as expressions of h and v by implicit differentiation of G(h, V_e(h)) = 0."""
    first = -derivative(G, h) / derivative(G, v)
    out = [first]
    for _ in range(order - 1):
        prev = out[-1]
        out.append(derivative(prev, h) + derivative(prev, v) * first)
    return tuple(out)


def closed_form(G: sp.Expr) -> sp.Expr | None:
    """V_e where G is linear in v (a unique root), else None."""
    try:
        poly = sp.Poly(G, v)
    except sp.PolynomialError:
        return None
    if poly.degree() != 1:
        return None
    c1, c0 = poly.all_coeffs()
    return identity.in_atoms(sp.together, -c0 / c1)


def find_equilibrium(model, F: sp.Expr, values: dict) -> Equilibrium:
    """V_e of the law at the parameter values: checked as the module docstring says (ModelError if refused)."""
    src = model.source
    if uniform_acceleration(F) == 0:
        raise ModelError(src, "F", "F(h, 0, v, h) = 0 for every headway and speed: every uniform flow is an equilibrium "
                                   "(a law driven by dv or h - h_back alone, as Gazis-Herman-Rothery's), so there is no "
                                   "equilibrium speed V_e(h); a car-following law here needs a unique V_e")
    G = reduced(uniform_acceleration(F))
    closed = closed_form(G)
    g_num = sp.lambdify((h, v), G.xreplace(values), "numpy")
    grid = scan_grid([G.xreplace(values).subs({h: H, v: 1})], model.h_range)
    speeds = np.concatenate([_V_GRID, _structural_speeds(G.xreplace(values))])
    speeds = np.unique(speeds[speeds > 0])
    with np.errstate(all="ignore"):
        table = np.asarray(g_num(grid[:, None], speeds[None, :]), dtype=float) * np.ones((len(grid), len(speeds)))
    # a root exactly on a grid speed (V_e = h on a grid shared by h and v) counts once: 0 is taken as +, nan as no sign
    signs = np.where(np.isfinite(table), np.where(table >= 0, 1.0, -1.0), 0.0)
    changes = (signs[:, :-1] * signs[:, 1:]) < 0
    counts = changes.sum(axis=1)
    if not counts.any():
        raise ModelError(src, "F", "no equilibrium with positive speed: F(h, 0, v, h) = 0 has no root v > 0 at any "
                                   f"headway in [{grid[0]:.3g}, {grid[-1]:.3g}]")
    branch = _free_flow_branch(counts)
    several = [i for i in branch if counts[i] > 1]
    if several:
        i = several[0]
        roots = speeds[:-1][changes[i]]
        raise ModelError(src, "F", f"several equilibria: F(h, 0, v, h) = 0 has {counts[i]} roots v > 0 at h = {grid[i]:.6g} "
                                   f"(near v = {', '.join(f'{r:.4g}' for r in roots[:4])}); V_e must be unique")
    idx = np.array(branch)
    first = np.argmax(changes[idx], axis=1)
    ve = _bisect(g_num, grid[idx], speeds[first], speeds[first + 1])
    derivs = implicit_derivatives(G)
    slope = sp.lambdify((h, v), derivs[0].xreplace(values), "numpy")
    with np.errstate(all="ignore"):
        slopes = np.asarray(slope(grid[idx], ve), dtype=float) * np.ones(len(idx))
    finite = np.isfinite(slopes)
    scale = np.max(np.abs(slopes[finite])) if finite.any() else 1.0
    if finite.any() and scale == 0:
        raise ModelError(src, "F", f"V_e does not depend on the headway (V_e' = 0 on the branch [{grid[idx[0]]:.6g}, "
                                   f"{grid[idx[-1]]:.6g}], V_e = {ve[0]:.6g}): a car-following law needs V_e increasing")
    falling = np.where(finite & (slopes < -1e-6 * scale))[0]
    fall = ""
    if falling.size:
        i = falling[0]
        peak = np.maximum.accumulate(np.where(np.isfinite(ve), ve, -np.inf))
        j = int(np.nanargmax(peak - ve))
        drop, top = float(peak[j] - ve[j]), float(peak[j])
        where = (f"V_e'(h) = -(F_h + F_hb)/F_v = {slopes[i]:.4g} < 0 at h = {grid[idx][i]:.6g} (v = {ve[i]:.4g}); it falls "
                 f"by {drop:.4g} ({100 * drop / top:.2g} % of the speed it fell from) down to h = {grid[idx][j]:.6g}")
        if not drop <= FALL_RTOL * top:
            raise ModelError(src, "F", f"V_e is not increasing: {where}; a car-following law needs V_e' >= 0")
        fall = (f"V_e dips: {where}, within {100 * FALL_RTOL:g} % of that speed (accepted: a U, V law with V "
                "decreasing)")
    return Equilibrium(G, closed, derivs, (float(grid[idx[0]]), float(grid[idx[-1]])), grid[idx], ve, dict(values),
                       np.where(finite, slopes, np.nan), fall)


def _bisect(g, hs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The bracketed roots of g(h, v) in v, to double precision (vectorised bisection)."""
    lo, hi = lo.astype(float), hi.astype(float)
    with np.errstate(all="ignore"):
        g_lo = np.asarray(g(hs, lo), dtype=float) * np.ones(len(hs))
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            g_mid = np.asarray(g(hs, mid), dtype=float) * np.ones(len(hs))
            left = np.sign(g_mid) == np.sign(g_lo)
            lo, g_lo = np.where(left, mid, lo), np.where(left, g_mid, g_lo)
            hi = np.where(left, hi, mid)
    return 0.5 * (lo + hi)


def _free_flow_branch(counts: np.ndarray) -> list[int]:
    """The grid indices of the last run of headways with at least one positive equilibrium (toward large h)."""
    last = int(np.nonzero(counts)[0][-1])
    start = last
    while start > 0 and counts[start - 1] > 0:
        start -= 1
    return list(range(start, last + 1))


def _structural_speeds(G: sp.Expr) -> np.ndarray:
    """Speeds where G has structure in v (the centres and scales of affine arguments of its functions)."""
    out = []
    for f in G.atoms(sp.Function):
        args = f.args
        if isinstance(f, sp.Piecewise):  # its pieces and the switches of its conditions
            args = [x for pair in f.args for x in (pair.expr, *(r.lhs - r.rhs for r in
                                                               pair.cond.atoms(sp.core.relational.Relational)))]
        for arg in args:
            try:
                poly = sp.Poly(arg, v)
            except sp.PolynomialError:
                continue
            if poly.degree() == 1:
                a = poly.all_coeffs()[0]
                if a.is_number and a != 0:
                    out += list(np.geomspace(1e-3, 1e3, 301) / abs(float(a)))
    return np.array(out, dtype=float)
