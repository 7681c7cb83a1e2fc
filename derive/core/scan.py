"""Where to look for the critical point: a headway grid on the model's own scale.

Models come in any units (headways in metres, kilometres, car lengths), so no fixed interval
fits all. Unless the model sets ``h_range``, the grid is the union of a logarithmic grid over
h in [1e-8, 1e8] (100 points per decade) and, around every place where the model's
functions have structure, a fine linear grid: the centre -b/a of each affine argument
a h + b of a function (tanh(0.13 (h - 5) - 1.57) is centred at h = 17.1 with scale 1/0.13)
and the positive roots of each polynomial in h (for rational functions such as
h^2/(1 + h^2)), each with +-40 scales at 800 points. A root is kept only when the sign
change is confirmed at working precision, so rounding in saturated tails never makes one.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..model import H

AUTO_RANGE = (1e-8, 1e8)
_PER_DECADE = 100
_HALF_WIDTH = 40  # scales on each side of a structural point
_POINTS = 801
_RANGE_POINTS = 4001


def structural_points(exprs) -> list[tuple[float, float]]:
    """(centre, scale) of each affine function argument and each positive polynomial root in the expressions."""
    out = set()
    for expr in exprs:
        for f in expr.atoms(sp.Function):
            for arg in f.args:
                if not arg.has(H):
                    continue
                poly = _polynomial(arg)
                if poly is None:
                    continue
                if poly.degree() == 1:
                    a, b = (float(c) for c in poly.all_coeffs())
                    if a != 0 and np.isfinite(a) and np.isfinite(b):
                        out.add((-b / a, 1 / abs(a)))
        for sub in sp.preorder_traversal(expr):
            if isinstance(sub, sp.Add | sp.Pow) and sub.has(H):
                poly = _polynomial(sub)
                if poly is not None and 1 <= poly.degree() <= 8:
                    coeffs = [complex(c) for c in poly.all_coeffs()]
                    for r in np.roots(coeffs):
                        if abs(r) > 0 and np.isfinite(r):
                            out.add((abs(r.real) if r.real > 0 else abs(r), abs(r)))
    return sorted(out)


def _polynomial(expr) -> sp.Poly | None:
    """expr as a polynomial in h with numeric coefficients, or None."""
    try:
        poly = sp.Poly(expr, H)
    except Exception:  # PolynomialError, GeneratorsNeeded, ... : not a polynomial in h
        return None
    return poly if all(c.is_number for c in poly.all_coeffs()) else None


def scan_grid(exprs, h_range: tuple[float, float] | None) -> np.ndarray:
    """The headways at which c0' is sampled for sign changes (sorted, positive)."""
    if h_range is not None:
        lo, hi = h_range
        return np.unique(np.concatenate([np.linspace(lo, hi, _RANGE_POINTS), np.geomspace(lo, hi, _RANGE_POINTS)]))
    lo, hi = AUTO_RANGE
    parts = [np.geomspace(lo, hi, int(np.log10(hi / lo) * _PER_DECADE) + 1)]
    for centre, scale in structural_points(exprs):
        a, b = max(lo, centre - _HALF_WIDTH * scale), min(hi, centre + _HALF_WIDTH * scale)
        if a < b:
            parts.append(np.linspace(a, b, _POINTS))
    return np.unique(np.concatenate(parts))


def refine_grid(grid: np.ndarray, lo: float, hi: float, points: int = 401) -> np.ndarray:
    """The grid's points inside (lo, hi) plus a linear grid of the interval itself, so that no piece,
    however short, is sampled too coarsely."""
    inside = grid[(grid > lo) & (grid < hi)]
    span_hi = min(hi, grid[-1])
    span_lo = max(lo, grid[0])
    if not span_lo < span_hi:
        return inside
    extra = np.linspace(span_lo, span_hi, points)[1:-1]
    return np.unique(np.concatenate([inside, extra]))
