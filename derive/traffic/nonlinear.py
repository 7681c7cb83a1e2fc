"""The nonlinear part N[r] of the lattice equation and its coefficients C_mn (eqs. def-N, N[r]).

With the car index as a continuous coordinate x of lattice spacing s (the paper's h), the
shift operator is e^{s d_x} and (eq. def-N, with the sign of the last term corrected,
docs/paper_notes.md, item 1)

    N[r]/a = U(h + r(x+s)) V(h + r(x)) - U(h + r(x)) V(h + r(x-s))
             - U'V (r(x+s) - r(x)) - U V' (r(x) - r(x-s)).

Expanding in powers of r (m of them) and of d_x (n in all) gives polynomials P_mn in
r, r', r'', ... . Each P_mn is split canonically as

    P_mn = s^n C_mn d_x^n (r^m) + remainder_mn,

where C_mn is fixed by the coefficient of r^{m-1} d_x^n r (m C_mn in d_x^n r^m) and the
remainder holds no such monomial. For m + n <= 5 the paper lists C21 ... C41 and one
remainder, -s^3 U'V' r' r'' (eq. N[r]; its power of the lattice spacing is s^n, item 2).
Since N[r] = (e^{s d_x} - 1)[...], every P_mn is a total derivative: the Euler operator
annihilates it (checked in :func:`is_total_derivative`).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..core.symbols import U_, V_, hirota_derivative, product_derivative

#: Expansion order: all terms r^m d_x^n with m >= 2 and m + n <= TOTAL_ORDER.
TOTAL_ORDER = 5

s = sp.Symbol("s", positive=True)  # lattice spacing (the paper's h in eq. N[r])
d = sp.symbols(f"r0:{TOTAL_ORDER + 2}")  # r, r', r'', ... at the point x


@dataclass(frozen=True)
class NonlinearExpansion:
    """P_mn, C_mn and remainders, generic in U_k, V_k."""

    terms: dict[tuple[int, int], sp.Expr]  # (m, n) -> P_mn (without the factor s^n)
    coefficients: dict[tuple[int, int], sp.Expr]  # (m, n) -> C_mn
    remainders: dict[tuple[int, int], sp.Expr]  # (m, n) -> remainder_mn (without s^n), nonzero only


def total_derivative(p: sp.Expr) -> sp.Expr:
    """d/dx of a polynomial in r, r', r'', ... (d_k -> d_{k+1})."""
    return sp.Add(*(sp.diff(p, d[k]) * d[k + 1] for k in range(len(d) - 1)))


def power_derivative(m: int, n: int) -> sp.Expr:
    """d_x^n (r^m) as a polynomial in r, r', ..."""
    p = d[0] ** m
    for _ in range(n):
        p = total_derivative(p)
    return sp.expand(p)


def is_total_derivative(p: sp.Expr) -> bool:
    """True when the Euler operator sum_k (-d_x)^k dP/d r^(k) vanishes (P = d_x Q)."""
    euler = 0
    for k in range(len(d) - 1):
        term = sp.diff(p, d[k])
        for _ in range(k):
            term = -total_derivative(term)
        euler += term
    return sp.expand(euler) == 0


def expand_nonlinear(order: int = TOTAL_ORDER) -> NonlinearExpansion:
    """Expand N[r]/a for generic U, V to total order m + n <= order."""
    eps = sp.Symbol("eps")  # bookkeeping: r ~ eps, s ~ eps
    shift = {+1: 0, -1: 0}
    for sign in (+1, -1):
        shift[sign] = sp.Add(*((sign * eps * s) ** k / sp.factorial(k) * d[k] for k in range(order)))
    here = d[0]

    def taylor(coeffs, y):
        return sp.Add(*(coeffs[j] * (eps * y) ** j / sp.factorial(j) for j in range(order + 1)))

    # r(x +- s) = sum_k (+-s)^k r^(k) / k!, each r carrying one eps.
    r_plus, r_minus = shift[+1], shift[-1]
    n_over_a = (
        taylor(U_, r_plus) * taylor(V_, here)
        - taylor(U_, here) * taylor(V_, r_minus)
        - U_[1] * V_[0] * eps * (r_plus - here)
        - U_[0] * V_[1] * eps * (here - r_minus)
    )
    series = sp.expand(sp.series(n_over_a, eps, 0, order + 1).removeO())

    terms: dict[tuple[int, int], sp.Expr] = {}
    for monomial, coeff in sp.Poly(series, eps, s, *d).terms():
        e_pow, s_pow, *d_pows = monomial
        m = sum(d_pows)
        n = sum(k * p for k, p in enumerate(d_pows))
        if m + n != e_pow or s_pow != n:
            raise AssertionError(f"inconsistent term r^{m} d^{n} with eps^{e_pow} s^{s_pow}")
        key = (m, n)
        mono = sp.Mul(*(d[k] ** p for k, p in enumerate(d_pows)))
        terms[key] = terms.get(key, 0) + sp.factor(coeff) * mono
    linear = {k: v for k, v in terms.items() if k[0] < 2 and sp.simplify(v) != 0}
    if linear:
        raise AssertionError(f"N[r] has linear terms {linear}: eq. def-N is inconsistent")

    coefficients, remainders = {}, {}
    for (m, n), p in sorted(terms.items()):
        if m < 2:
            continue
        p = sp.expand(p)
        lead = p.coeff(d[0] ** (m - 1) * d[n]) if n > 0 else p.coeff(d[0] ** m)
        c_mn = sp.factor(lead / m) if n > 0 else sp.factor(lead)
        coefficients[(m, n)] = c_mn
        rest = sp.expand(p - c_mn * power_derivative(m, n))
        if rest != 0:
            remainders[(m, n)] = sp.factor(rest)
        terms[(m, n)] = p
    return NonlinearExpansion({k: v for k, v in terms.items() if k[0] >= 2}, coefficients, remainders)


def paper_coefficients() -> dict[tuple[int, int], sp.Expr]:
    """The C_mn printed after eq. (N[r]), written with the generic symbols."""
    return {
        (2, 1): product_derivative(2) / 2,
        (2, 2): hirota_derivative(1) / 4,
        (2, 3): product_derivative(2) / 12,
        (3, 1): product_derivative(3) / 6,
        (3, 2): hirota_derivative(2) / 12,
        (4, 1): product_derivative(4) / 24,
    }


def paper_remainders() -> dict[tuple[int, int], sp.Expr]:
    """The one non-power term printed in eq. (N[r]): -h^3 U'V' r' r''."""
    return {(2, 3): -U_[1] * V_[1] * d[1] * d[2]}
