"""One tanh per site for granular models whose U~ and phi' allow it (exact addition formulas).

See :func:`shared_tanh_forms`; the noisy stepper uses the forms when the generated module's
SHARED_TANH is True.
"""

from __future__ import annotations

import mpmath
import sympy as sp


def prefer_tanh(expr: sp.Expr) -> sp.Expr:
    """Even powers of sech written through tanh (sech^2 = 1 - tanh^2), so that phi' of the
    paper's sech^2 costs one vectorisable tanh and no cosh."""
    def even_sech(e):
        return e.is_Pow and isinstance(e.base, sp.sech) and e.exp.is_integer and e.exp.is_even

    return expr.replace(even_sech, lambda e: (1 - sp.tanh(e.base.args[0]) ** 2) ** (e.exp / 2))


#: Largest multiple n of the shared angle accepted by :func:`shared_tanh_forms`: tanh(n X) is a
#: rational of degree |n| in tanh X, so larger n would make long kernels for little gain.
_SHARED_MAX_MULTIPLE = 4


def _tanh_sum(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """tanh(x + y) from a = tanh x, b = tanh y (exact; the denominator 1 + ab > 0 for real x, y)."""
    return (a + b) / (1 + a * b)


def _tanh_multiple(n: int, s: sp.Expr) -> sp.Expr:
    """tanh(n X) from s = tanh X by repeated addition (tanh is odd, so n < 0 flips the sign)."""
    out = sp.Integer(0)
    for _ in range(abs(n)):
        out = _tanh_sum(out, s)
    return out if n >= 0 else -out


def _affine(arg: sp.Expr, var: sp.Symbol):
    """(a, b) with arg = a var + b, a a nonzero rational and b a real constant; None otherwise."""
    a, b = sp.expand(arg).as_independent(var, as_Add=True)[::-1]
    a = sp.simplify(a / var)
    if a.free_symbols or not (a.is_Rational and a != 0) or b.free_symbols or not b.is_real:
        return None
    return a, b


def shared_tanh_forms(U: sp.Expr, dphi: sp.Expr, y: sp.Symbol):
    """Bond and site terms of eq. (1d_powder) through one tanh per site, when the model allows it.

    The stepper needs, per particle and RK4 stage, U~(m_i) at the bond midpoint
    m_i = (y_i + y_{i+1})/2 and phi'(y_i) at the site. Written through tanh (see
    :func:`_prefer_tanh`) these are two tanh evaluations, the dominant cost of a step. If
    every tanh in U~(m) has an argument a_j m + b_j and every tanh in phi'(y) one c_k y + d_k,
    with rational slopes that are integer multiples of one g (a_j/2 = n_j g, c_k = n_k g),
    then with X = g y + o and s = tanh X, one per site, the exact identities
    tanh(x + y) = (tanh x + tanh y)/(1 + tanh x tanh y) and tanh(n X) (repeated addition)
    give tanh(a_j m + b_j) = tanh(n_j X_i + n_j X_{i+1} + (b_j - 2 n_j o)) and
    tanh(c_k y + d_k) = tanh(n_k X + (d_k - n_k o)) as rationals in s_i, s_{i+1} and the
    constants tanh(b_j - 2 n_j o), tanh(d_k - n_k o). The offset o = b_1/(2 n_1) makes the
    first bond tanh constant-free, so at the bonds (evaluated near h_c) there is no
    cancellation against a constant. All denominators are products of 1 + ab with |a|, |b| < 1,
    so they are positive and the forms are finite for every real y (|s| <= 1); the
    addition formulas are accurate in absolute error, which is what the rhs needs.

    Returns None when the model has no such structure (no tanh, another function of the
    variable, a non-affine or irrational-slope argument, or |n| > _SHARED_MAX_MULTIPLE);
    otherwise a dict with 'slope' g, 'offset' o, 'bond' (in s, s_next) and 'force' (in s),
    each factored by sympy into one fraction (products keep factors like 1 - s^2 accurate).
    """
    m, s, s_next = sp.Symbol("m"), sp.Symbol("s"), sp.Symbol("s_next")
    bond, force = prefer_tanh(U.subs(y, m)), prefer_tanh(dphi)
    terms = []
    for expr, var, half in ((bond, m, sp.Rational(1, 2)), (force, y, sp.Integer(1))):
        atoms = sorted((t for t in expr.atoms(sp.tanh) if var in t.free_symbols), key=sp.default_sort_key)
        stripped = expr.subs({t: sp.Dummy() for t in atoms})
        if var in stripped.free_symbols:
            return None  # another function of the variable (or tanh of a non-affine argument inside one)
        for t in atoms:
            ab = _affine(t.args[0], var)
            if ab is None:
                return None
            terms.append((expr is bond, t, ab[0] * half, ab[1]))
    if not any(is_bond for is_bond, *_ in terms) or not any(not is_bond for is_bond, *_ in terms):
        return None  # nothing to share between the bond and the site
    g = terms[0][2]
    for _, _, slope, _ in terms[1:]:
        g = sp.gcd(g, slope)
    g = abs(g)
    multiples = [slope / g for _, _, slope, _ in terms]
    if any(not k.is_Integer or abs(k) > _SHARED_MAX_MULTIPLE for k in multiples):
        return None
    first = next(i for i, term in enumerate(terms) if term[0])
    offset = terms[first][3] / (2 * multiples[first])
    bond_subs, force_subs = {}, {}
    for (is_bond, t, _, b), k in zip(terms, multiples, strict=True):
        k = int(k)
        if is_bond:
            rest = sp.simplify(b - 2 * k * offset)
            value = _tanh_sum(_tanh_multiple(k, s), _tanh_multiple(k, s_next))
            bond_subs[t] = value if rest == 0 else _tanh_sum(value, sp.tanh(rest))
        else:
            rest = sp.simplify(b - k * offset)
            value = _tanh_multiple(k, s)
            force_subs[t] = value if rest == 0 else _tanh_sum(value, sp.tanh(rest))
    return {"slope": g, "offset": offset,
            "bond": sp.factor(sp.cancel(bond.subs(bond_subs))),
            "force": sp.factor(sp.cancel(force.subs(force_subs)))}


def check_shared_forms(forms: dict, U: sp.Expr, dphi: sp.Expr, y: sp.Symbol) -> None:
    """The shared-tanh forms against the direct ones at 40 digits (an error here is a bug in
    the transformation, never a property of the model): raise if they differ anywhere."""
    m, s, s_next = sp.Symbol("m"), sp.Symbol("s"), sp.Symbol("s_next")
    site = sp.lambdify(y, sp.tanh(forms["slope"] * y + forms["offset"]), "mpmath")
    bond_from = sp.lambdify((s, s_next), forms["bond"], "mpmath")
    force_from = sp.lambdify(s, forms["force"], "mpmath")
    bond, force = sp.lambdify(m, U.subs(y, m), "mpmath"), sp.lambdify(y, dphi, "mpmath")
    with mpmath.workdps(40):
        for a, b in ((0.3, 2.9), (1.7, 2.2), (2.0, 2.0), (4.5, 0.8), (-0.6, 7.0)):
            a, b = mpmath.mpf(a), mpmath.mpf(b)
            err = max(abs(bond_from(site(a), site(b)) - bond((a + b) / 2)), abs(force_from(site(a)) - force(a)))
            if err > mpmath.mpf(10) ** -30:
                raise AssertionError(f"shared-tanh forms differ from the direct ones by {err} at ({a}, {b})")
