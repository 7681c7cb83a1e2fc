"""Exact decisions of the derivation's symbolic identities, without sympy's ``simplify``.

Every identity of the generic derivation that must vanish is, once its transcendental parts are
named, a rational function of finitely many atoms: symbols, roots of symbols (``sqrt(gamma)``),
and other subexpressions (``tanh(theta z)``, ``R(z, t)``, a derivative) taken as independent
indeterminates. :func:`rational_residual` carries the expression into sympy's sparse polynomial
ring over the rationals in those atoms, as a numerator and a denominator (no gcd is taken: only
whether the numerator vanishes matters), and returns the numerator. The decision is exact
arithmetic, never a floating-point test, and it is sound: a polynomial that is zero in
independent indeterminates stays zero whatever values (and relations) the atoms have. It can
err only by refusing an identity that needs a relation between atoms other than
``b**(p/q) = (b**(1/q))**p`` for a symbol b (applied here); a caller whose identity needs more
rewrites its atoms first (:func:`derive.traffic.kink.rationalise` writes beta and theta_pm
through one u, so that sqrt(beta^2 + 2) disappears).

sympy's ``simplify`` decides the same identities by heuristics and is 10-100x slower on them.
"""

from __future__ import annotations

from math import lcm

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.rings import ring


def _atoms(expr: sp.Expr, roots: dict[sp.Expr, int], others: set[sp.Expr]) -> None:
    """Collect the indeterminates: symbol bases with the lcm of their exponents' denominators, and opaque atoms."""
    stack = [expr]
    while stack:
        e = stack.pop()
        if e.is_Number or e is sp.I:
            if not e.is_Rational:  # a float would make the decision inexact; I would need I**2 = -1
                raise ValueError(f"not a rational number: {e}")
        elif e.is_Symbol:
            roots.setdefault(e, 1)
        elif e.is_Add or e.is_Mul:
            stack.extend(e.args)
        elif e.is_Pow and e.exp.is_Integer:
            stack.append(e.base)
        elif e.is_Pow and e.exp.is_Rational and e.base.is_Symbol:
            roots[e.base] = lcm(roots.get(e.base, 1), int(e.exp.q))
        else:
            others.add(e)


def _to_ring(expr: sp.Expr):
    """(numerator, denominator, ring, {generator: sympy atom}) of expr in the polynomial ring of its atoms."""
    roots: dict[sp.Expr, int] = {}
    others: set[sp.Expr] = set()
    _atoms(expr, roots, others)
    root_syms = {b: (sp.Dummy(f"{b}_root") if q > 1 else b) for b, q in roots.items()}
    gens = sorted(root_syms.values(), key=sp.default_sort_key) + sorted(others, key=sp.default_sort_key)
    if not gens:
        return sp.Rational(expr), sp.Integer(1), None, {}
    R, *G = ring(gens, QQ)
    gen_of = dict(zip(gens, G, strict=True))
    one = R.one
    memo: dict[sp.Expr, tuple] = {}

    def power(pair, k: int):
        n, d = pair
        return (n**k, d**k) if k >= 0 else (d**-k, n**-k)

    def conv(e):
        if e in memo:
            return memo[e]
        if e.is_Number:
            r = (R(QQ.convert(e)), one)
        elif e.is_Symbol:
            r = (gen_of[root_syms[e]] ** roots[e], one)
        elif e in gen_of:
            r = (gen_of[e], one)
        elif e.is_Add:  # over the lcm of the denominators, so that repeated factors do not pile up
            n, d = R.zero, one
            for a in e.args:
                an, ad = conv(a)
                if ad == d:
                    n = n + an
                    continue
                common = d.gcd(ad)
                n, d = n * ad.exquo(common) + an * d.exquo(common), d * ad.exquo(common)
            r = (n, d)
        elif e.is_Mul:
            n, d = one, one
            for a in e.args:
                an, ad = conv(a)
                n, d = n * an, d * ad
            r = (n, d)
        elif e.is_Pow and e.exp.is_Integer:
            r = power(conv(e.base), int(e.exp))
        else:  # b**(p/q) of a symbol b: (b**(1/lcm))**(p lcm/q)
            k = e.exp * roots[e.base]
            r = power((gen_of[root_syms[e.base]], one), int(k))
        memo[e] = r
        return r

    n, d = conv(expr)
    back = {root_syms[b]: b ** sp.Rational(1, q) for b, q in roots.items() if q > 1}
    return n, d, R, back


def rational_residual(expr: sp.Expr) -> sp.Expr:
    """The numerator of ``expr`` over one common denominator, as a sympy expression: exactly 0 when
    ``expr`` vanishes identically as a rational function of its atoms (see the module docstring)."""
    n, _, R, back = _to_ring(sp.sympify(expr))
    if R is None:
        return sp.Rational(n)
    return n.as_expr().xreplace(back) if n else sp.Integer(0)


def vanishes(expr: sp.Expr) -> bool:
    """True when ``expr`` is identically 0 as a rational function of its atoms (:func:`rational_residual`)."""
    n, _, R, _ = _to_ring(sp.sympify(expr))
    return n == 0 if R is None else not n


def _drop_common_monomial(n, d):
    """n/d with the largest monomial dividing both taken out (cheap; no polynomial gcd)."""
    monoms = list(n.itermonoms()) + list(d.itermonoms())
    common = tuple(min(m[i] for m in monoms) for i in range(len(monoms[0])))
    if not any(common):
        return n, d
    R = n.ring

    def div(p):
        return R({tuple(a - b for a, b in zip(m, common, strict=True)): c for m, c in p.items()})

    return div(n), div(d)


def combine(*parts: sp.Expr) -> sp.Expr:
    """The sum of ``parts`` as one fraction num/den, num and den expanded polynomials in the atoms, with their common
    monomial factor taken out (so a root b**(1/q) of a symbol that cancels becomes powers of b again); a cheap
    ``together`` (no polynomial gcd)."""
    n, d, R, back = _to_ring(sp.Add(*parts))
    if R is None:
        return sp.Rational(n)
    if n:
        n, d = _drop_common_monomial(n, d)
    return n.as_expr().xreplace(back) / d.as_expr().xreplace(back)


def _opaque(expr: sp.Expr, names: dict[sp.Expr, sp.Dummy]) -> sp.Expr:
    """expr with every subexpression that is not a sum, product, integer power or root of a symbol named by a dummy."""
    if expr.is_Atom:
        return expr
    if expr.is_Add or expr.is_Mul or (expr.is_Pow and (expr.exp.is_Integer or (expr.exp.is_Rational and expr.base.is_Symbol))):
        return expr.func(*(_opaque(a, names) for a in expr.args))
    if expr.is_Pow and expr.exp.is_negative:  # 1/sqrt(1 + v^2): a denominator, as sympy has it
        return 1 / _opaque(expr.base ** -expr.exp, names)
    return names.setdefault(expr, sp.Dummy(f"atom{len(names)}"))


def in_atoms(operation, expr: sp.Expr) -> sp.Expr:
    """``operation`` (sp.factor, sp.together ...) applied to expr as a rational function of its opaque atoms, each
    named as one indeterminate first.

    sympy alone writes exp(k h) as exp(h)**k and exp(-k h) as 1/exp(k h): for a law with exp(-h/1e-4) the first is a
    polynomial of degree 10^4 in exp(h), which ``factor`` never finishes, and the second a denominator exp(10^4 h)
    that ``together`` multiplies through (overflowing beyond h = 0.07). Named first, the atom stays one indeterminate
    of degree 1 in the numerator."""
    names: dict[sp.Expr, sp.Dummy] = {}
    named = _opaque(sp.sympify(expr), names)
    return operation(named).xreplace({d: e for e, d in names.items()})


def name_free_of(expr: sp.Expr, x: sp.Symbol, names: dict[sp.Expr, sp.Dummy]) -> sp.Expr:
    """expr with every largest subexpression free of x named by a dummy (recorded in names): what remains is x's
    structure alone, so that ``sp.expand`` and ``sp.Poly(.., x)`` of it cost nothing for the size of the rest."""
    if not expr.has(x):
        return expr if expr.is_Number else names.setdefault(expr, sp.Dummy(f"free{len(names)}"))
    if expr.is_Atom:
        return expr
    return expr.func(*(name_free_of(a, x, names) for a in expr.args))


def factor_in_atoms(expr: sp.Expr) -> sp.Expr:
    """``sp.factor`` of expr as a rational function of its opaque atoms (:func:`in_atoms`)."""
    return in_atoms(sp.factor, expr)


def lowest_terms(expr: sp.Expr) -> sp.Expr:
    """A rational function as p/q in lowest terms (sp.cancel), p and q expanded, with both signs flipped when q's
    constant term is negative: for the solvability results this is the form ``sp.simplify`` gave (which the generated
    modules print), without its heuristics (10-20x faster)."""
    n, d = sp.fraction(sp.cancel(expr))
    const = d.as_coeff_add()[0] if d.is_Add else (d if d.is_Number else sp.S.Zero)
    if const < 0:
        n, d = sp.expand(-n), sp.expand(-d)
    return n / d
