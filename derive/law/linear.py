"""Linear theory of any law about its uniform flow: the exact ring dispersion relation and what follows.

Linearise x_n'' = F(h_n, dv_n, v_n, h_back_n) about h_n = h, v_n = V_e(h) with the slopes
F_h, F_dv, F_v, F_hb (at dv = 0, h_back = h). A Fourier mode x_n = X exp(lambda t + i theta n)
(and with it the headway r_n = x_{n+1} - x_n, which only gains the factor e^{i theta} - 1) solves

    lambda^2 - lambda [F_v + F_dv (e^{i theta} - 1)] - F_h (e^{i theta} - 1) - F_hb (1 - e^{-i theta}) = 0,

exactly, for every wavenumber theta (theta = q h per car). Its slow root, the one that vanishes with
theta, is lambda = 2 C / (sqrt(B^2 + 4 C) - B) with B = F_v + F_dv (e^{i theta} - 1) and
C = F_h (e^{i theta} - 1) + F_hb (1 - e^{-i theta}) (the form without cancellation). Its long-wave
expansion lambda = sum_j k_j theta^j starts with k_1 = i c, c = -(F_h + F_hb) / F_v = V_e'(h) (the
kinematic wave, differentiating F(h, 0, V_e(h), h) = 0), and

    k_2 = [F_dv c - c^2 + (F_h - F_hb) / 2] / F_v.

With F_v < 0 (the car relaxes to its equilibrium speed) the flow is string unstable iff k_2 > 0, i.e.

    S = (F_h + F_hb)^2 + F_dv (F_h + F_hb) F_v - (F_h - F_hb) F_v^2 / 2 > 0;

without h_back, S = F_h (F_h + F_dv F_v - F_v^2 / 2): Wilson & Ward (2011): unstable iff
F_h > F_v^2 / 2 - F_dv F_v. The U, V form F = a (U V_back - v) gives k_2 = c0^2 / a - D_h / 2, the
neutral curve a_n = 2 c0^2 / D_h of eq. (neutral). A single car behind a leader at constant speed
(platoon, or local, stability) obeys lambda^2 - (F_v - F_dv) lambda + (F_h - F_hb) = 0: stable iff
F_v - F_dv < 0 and F_h - F_hb > 0.
"""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

#: The slopes of F at the uniform flow, as symbols of the generic formulas.
Fh, Fdv, Fv, Fhb = sp.symbols("F_h F_dv F_v F_hb", real=True)
theta, lam = sp.symbols("theta lambda")
DISPERSION_ORDER = 4


def dispersion_polynomial() -> sp.Expr:
    """The exact ring dispersion relation P(lambda, theta) = 0 (module docstring)."""
    z = sp.exp(sp.I * theta) - 1
    return lam**2 - lam * (Fv + Fdv * z) - Fh * z - Fhb * (1 - sp.exp(-sp.I * theta))


def string_index() -> sp.Expr:
    """S: the flow is string unstable iff S > 0 (F_v < 0); k_2 = -S / F_v^3."""
    return (Fh + Fhb) ** 2 + Fdv * (Fh + Fhb) * Fv - (Fh - Fhb) * Fv**2 / 2


@lru_cache(maxsize=4)
def dispersion_coefficients(order: int = DISPERSION_ORDER) -> tuple[sp.Expr, ...]:
    """k_0..k_order of the slow root lambda = sum k_j theta^j, order by order in the exact relation.

    e^{+-i theta} enter as their Taylor polynomials to the order needed (exact for these coefficients), so that
    each order is a linear equation -F_v k_j + (lower orders) = 0 (no series of exponentials, no simplify)."""
    ks = sp.symbols(f"k0:{order + 1}")
    e_plus = sum((sp.I * theta) ** j / sp.factorial(j) for j in range(order + 1))
    e_minus = sum((-sp.I * theta) ** j / sp.factorial(j) for j in range(order + 1))
    trial = sum(ks[j] * theta**j for j in range(1, order + 1))
    poly = sp.Poly(sp.expand(trial**2 - trial * (Fv + Fdv * (e_plus - 1)) - Fh * (e_plus - 1) - Fhb * (1 - e_minus)), theta)
    solved: dict = {ks[0]: sp.Integer(0)}
    for j in range(1, order + 1):
        coeff = sp.expand(poly.coeff_monomial(theta**j).subs(solved))
        a1 = coeff.coeff(ks[j])
        solved[ks[j]] = sp.factor(sp.expand(-(coeff - a1 * ks[j]) / a1))
    return tuple(solved[k] for k in ks)


def dispersion_values(fh, fdv, fv, fhb, order: int = DISPERSION_ORDER) -> tuple:
    """k_0..k_order at numerical slopes (mpmath), by the same order-by-order recursion in numbers."""
    from .reduction import _dispersion

    return _dispersion({(1, 0, 0, 0): fh, (0, 1, 0, 0): fdv, (0, 0, 1, 0): fv, (0, 0, 0, 1): fhb}, order)


def wilson_ward_residual() -> sp.Expr:
    """S - F_h (F_h + F_dv F_v - F_v^2 / 2) without h_back: must be 0 (the criterion reduces to Wilson & Ward 2011)."""
    return sp.expand(string_index().subs(Fhb, 0) - Fh * (Fh + Fdv * Fv - Fv**2 / 2))


def k2_residual() -> sp.Expr:
    """k_2 + S / F_v^3: must be 0 (string instability is k_2 > 0 exactly when S > 0, for F_v < 0)."""
    return sp.simplify(dispersion_coefficients(2)[2] + string_index() / Fv**3)
