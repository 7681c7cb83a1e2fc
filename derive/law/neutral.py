"""The slopes of a law at its uniform flow, the string index S and the closed-form neutral curve in the control.

The neutral curve p_n(h) is the control value at which S(h, V_e(h), p) changes sign (the long-wave
coefficient k_2 of :mod:`derive.law.linear` vanishes). Where S, written in q = sqrt(p), is a
polynomial whose terms above its lowest power are even in q and of degree 1 in p, p_n is that
closed form (the U, V form: a_n = 2 c0^2 / D_h, eq. neutral); otherwise :mod:`derive.law.derivation`
finds the sign change of S in p on a logarithmic grid of 12 decades around the default, refined at the
working precision (and, in the generated module, by a compiled bracketing kernel).
"""

from __future__ import annotations

import sympy as sp

from ..core import identity
from . import linear
from .variables import derivative, dv, h, h_back, v

P_DECADES = 6  # the neutral value is sought within 10^+-6 of the control's default
_P_POINTS = 241


def slopes(F: sp.Expr) -> dict[sp.Symbol, sp.Expr]:
    """F_h, F_dv, F_v, F_hb at the uniform flow (dv = 0, h_back = h), as expressions of h, v and the parameters.

    A Heaviside step in dv gives the mean of its one-sided slopes (sympy's Heaviside(0) = 1/2); the
    DiracDelta of its derivative only multiplies dv and vanishes there."""
    out = {}
    for sym, var in ((linear.Fh, h), (linear.Fdv, dv), (linear.Fv, v), (linear.Fhb, h_back)):
        d = derivative(F, var)
        out[sym] = d.subs({dv: 0}).subs({h_back: h})
    return out


def full_slopes(F: sp.Expr) -> list[sp.Expr]:
    """F_h, F_dv, F_v, F_hb at any state (h, dv, v, h_back): the acceleration_slopes kernel."""
    return [derivative(F, var) for var in (h, dv, v, h_back)]


def index_expression(F: sp.Expr) -> sp.Expr:
    """S(h, v, parameters): string unstable iff S > 0 (with F_v < 0)."""
    return linear.string_index().xreplace(slopes(F))


def closed_neutral(S: sp.Expr, p: sp.Symbol) -> sp.Expr | None:
    """p_n as an expression of h and v where S is, in q = sqrt(p), c_m q^m + q^m (c_2k+m q^2k...) of degree 1 in p."""
    q = sp.Symbol("q", positive=True)
    num = identity.in_atoms(lambda e: sp.numer(sp.together(e)), S.xreplace({p: q**2}))
    # q's polynomial structure only: every subexpression free of q is one indeterminate while it is expanded (expanded
    # whole, the smooth Gipps law's (V_s^-4 + v0^-4)^(-5/4) and its kin never finished)
    names: dict[sp.Expr, sp.Dummy] = {}
    try:
        poly = sp.Poly(sp.expand(identity.name_free_of(num, q, names)), q)
    except sp.PolynomialError:
        return None
    if any(c.has(q) for c in poly.coeffs()):
        return None
    back = {d: e for e, d in names.items()}
    # the coefficients as expressions again (a Poly of them would look for a domain over all their atoms: no end
    # either), without the ones that vanish identically
    coeffs = {m[0]: c.xreplace(back) for m, c in poly.as_dict().items()}
    coeffs = {k: c for k, c in coeffs.items() if not _vanishes(c)}
    if not coeffs:
        return None
    low = min(coeffs)
    if sorted(k - low for k in coeffs) != [0, 2]:
        return None
    c_low, c_high = coeffs[low], coeffs[low + 2]
    closed = identity.factor_in_atoms(-c_low / c_high)
    # a piece of a Piecewise law where the index does not depend on p (c_high = 0: a flat piece of V_e) has no neutral
    # value there (sympy's zoo, which no printer takes): the numerical neutral curve handles such a law
    return None if closed.has(sp.zoo, sp.oo, -sp.oo, sp.nan) else closed


def _vanishes(c: sp.Expr) -> bool:
    """c = 0 identically in its atoms (a coefficient with a float in it is taken as it stands)."""
    try:
        return identity.vanishes(c)
    except ValueError:
        return c == 0
