"""Non-smooth model functions: Max, Min, Abs, Heaviside, sign and Piecewise, split into smooth pieces.

The weakly nonlinear theory is local at the critical point, so a model whose functions are
smooth only piecewise (a clipped optimal velocity, a smooth step) can be derived when h_c
lies inside a smooth piece. Every such function is first written as a Piecewise
(:func:`piecewise_form`); the boundaries of its conditions are the headways where it may not
be smooth (:func:`breakpoints`, found numerically on the scan grid and refined by mpmath);
between two consecutive boundaries every Piecewise takes one branch, so the functions there
are ordinary sympy expressions (:func:`pieces`). The derivation works on the piece that
contains h_c; the generated kernels evaluate the whole function, clipping included.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mpmath
import numpy as np
import sympy as sp

from ..model import H

#: Functions that are smooth only piecewise and that sympy can rewrite as a Piecewise.
NON_SMOOTH = (sp.Max, sp.Min, sp.Abs, sp.Heaviside, sp.sign, sp.Piecewise)
#: Functions with no smooth pieces of use here (step counts, remainders, complex parts).
UNSUPPORTED = (sp.floor, sp.ceiling, sp.frac, sp.Mod, sp.DiracDelta, sp.re, sp.im, sp.arg)


@dataclass(frozen=True)
class Breakpoint:
    """A headway where a model function may not be smooth."""

    h: mpmath.mpf
    function: str  # which model function
    kind: str  # "kink" (continuous, a derivative jumps), "jump" (the function jumps) or "smooth" (a branch boundary it does not feel)


@dataclass(frozen=True)
class Piece:
    """An interval (lo, hi) on which every model function is one smooth expression."""

    lo: mpmath.mpf
    hi: mpmath.mpf
    functions: dict[str, sp.Expr]

    def contains(self, h) -> bool:
        return self.lo < h < self.hi


def is_non_smooth(expr: sp.Expr) -> bool:
    return expr.has(*NON_SMOOTH)


def unsupported(expr: sp.Expr) -> str | None:
    """The name of a function in expr that has no usable smooth pieces, or None."""
    for f in UNSUPPORTED:
        if expr.has(f):
            return f.__name__
    return None


#: larger expressions keep their Piecewise parts where they are: folding them into one Piecewise multiplies the
#: branches (measured: IDM+'s neutral-curve extremum, 706 operations with two Min, took a minute to fold)
FOLD_MAX_OPS = 200


def piecewise_form(expr: sp.Expr) -> sp.Expr:
    """expr with Max, Min, Abs, Heaviside and sign written as Piecewise (folded into one where the expression is
    small, FOLD_MAX_OPS); smooth expressions unchanged. Either form prints as nested conditional expressions."""
    if not is_non_smooth(expr):
        return expr
    pieces = expr.rewrite(sp.Piecewise)
    return sp.piecewise_fold(pieces) if sp.count_ops(expr) <= FOLD_MAX_OPS else pieces


def _boundary_functions(expr: sp.Expr) -> list[sp.Expr]:
    """lhs - rhs of every relational condition in a Piecewise form."""
    return [rel.lhs - rel.rhs for rel in expr.atoms(sp.core.relational.Relational) if rel.has(H)]


def breakpoints(functions: dict[str, sp.Expr], grid: np.ndarray) -> list[tuple[mpmath.mpf, str]]:
    """(h, function) for every root of a condition boundary on the grid's span, refined at working precision."""
    out = []
    for name, expr in functions.items():
        for g in _boundary_functions(piecewise_form(expr)):
            f_np, f_mp = sp.lambdify(H, g, "numpy"), sp.lambdify(H, g, "mpmath")
            with np.errstate(all="ignore"):
                values = np.broadcast_to(np.asarray(f_np(grid), dtype=float), grid.shape)
            for lo, hi in sign_changes(grid, values):
                out.append((refine_root(f_mp, mpmath.mpf(lo), mpmath.mpf(hi)), name))
    return sorted(set(out), key=lambda p: p[0])


def active_branch(expr: sp.Expr, h0) -> sp.Expr:
    """The smooth expression a Piecewise form takes at h0 (each Piecewise replaced by the branch true there)."""
    def pick(pw: sp.Piecewise):
        for branch, cond in pw.args:
            if cond is sp.true or bool(sp.lambdify(H, cond, "mpmath")(h0)):
                return branch
        return sp.nan

    out = expr
    while out.has(sp.Piecewise):
        inner = [p for p in out.atoms(sp.Piecewise) if not any(q.has(sp.Piecewise) for q, _ in p.args)]
        out = out.xreplace({p: pick(p) for p in inner})
    return out


def pieces(functions: dict[str, sp.Expr], cuts: list[mpmath.mpf], lo: mpmath.mpf, hi: mpmath.mpf) -> list[Piece]:
    """The smooth pieces of the functions between consecutive cuts on (lo, hi)."""
    edges = [lo, *[c for c in cuts if lo < c < hi], hi]
    forms = {name: piecewise_form(expr) for name, expr in functions.items()}
    out = []
    for a, b in itertools.pairwise(edges):
        mid = (a + b) / 2 if b != mpmath.inf else a + 1 + abs(a)
        out.append(Piece(a, b, {name: active_branch(f, mid) for name, f in forms.items()}))
    return out


def classify(points: list[tuple[mpmath.mpf, str]], functions: dict[str, sp.Expr], pcs: list[Piece]) -> list[Breakpoint]:
    """Each boundary as a jump, a kink or smooth, from the one-sided values of the function and its slope."""
    out = []
    for h0, name in points:
        left = next((p for p in pcs if p.hi == h0), None)
        right = next((p for p in pcs if p.lo == h0), None)
        if left is None or right is None:
            continue
        fl, fr = (sp.lambdify(H, p.functions[name], "mpmath") for p in (left, right))
        scale = max(abs(fl(h0)), abs(fr(h0)), mpmath.mpf(1) / 10**10)
        tol = mpmath.mpf(10) ** (-mpmath.mp.dps // 2) * scale
        if abs(fl(h0) - fr(h0)) > tol:
            kind = "jump"
        else:
            dl, dr = mpmath.diff(fl, h0), mpmath.diff(fr, h0)
            kind = "kink" if abs(dl - dr) > mpmath.mpf(10) ** (-mpmath.mp.dps // 3) * max(1, abs(dl), abs(dr)) else "smooth"
        out.append(Breakpoint(h0, name, kind))
    return out


def sign_changes(grid: np.ndarray, values: np.ndarray) -> list[tuple[float, float]]:
    """Brackets (x_i, x_j) where finite nonzero values change sign; exact zeros between them are skipped
    (a saturated function evaluates to 0 in double precision far from its features)."""
    ok = np.isfinite(values) & (values != 0)
    x, y = grid[ok], values[ok]
    flips = np.nonzero(np.sign(y[:-1]) != np.sign(y[1:]))[0]
    return [(float(x[i]), float(x[i + 1])) for i in flips]


def refine_root(f, lo: mpmath.mpf, hi: mpmath.mpf) -> mpmath.mpf:
    """A bracketed root to working precision; bisection when Anderson's method stalls."""
    try:
        root = mpmath.findroot(f, (lo, hi), solver="anderson")
        if lo <= root <= hi:
            return root
    except (ValueError, ZeroDivisionError):
        pass
    return mpmath.findroot(f, (lo, hi), solver="bisect", verify=False)
