"""Symbolic results for generic U, V against the paper's formulas, and the general selection."""

from __future__ import annotations

import mpmath
import pytest
import sympy as sp

from derive.core import linear
from derive.core.symbols import U_, V_, hirota_derivative, product_derivative
from derive.traffic import kink, nonlinear
from derive.traffic.derivation import generic_traffic


def test_every_symbolic_identity_holds():
    checks = generic_traffic().checks
    assert len(checks) >= 20
    bad = {k: v for k, v in checks.items() if v != 0}
    assert not bad


def test_c_mn_against_the_paper_list():
    c = nonlinear.expand_nonlinear().coefficients
    assert sp.simplify(c[(2, 1)] - product_derivative(2) / 2) == 0
    assert sp.simplify(c[(2, 2)] - hirota_derivative(1) / 4) == 0
    assert sp.simplify(c[(2, 3)] - product_derivative(2) / 12) == 0
    assert sp.simplify(c[(3, 1)] - product_derivative(3) / 6) == 0
    assert sp.simplify(c[(3, 2)] - hirota_derivative(2) / 12) == 0
    assert sp.simplify(c[(4, 1)] - product_derivative(4) / 24) == 0


def test_the_only_non_power_term_is_the_printed_one():
    rem = nonlinear.expand_nonlinear().remainders
    assert set(rem) == {(2, 3)}
    assert sp.expand(rem[(2, 3)] + U_[1] * V_[1] * nonlinear.d[1] * nonlinear.d[2]) == 0


def test_printed_sign_of_def_n_would_leave_a_linear_term():
    """Paper-notes item 1: with the printed '+ U V' (1 - e^{-h d_x}) r' the O(r) part survives."""
    x, s, eps = sp.symbols("x s eps")
    r = sp.Function("r")
    u = sum(U_[k] * (eps * sp.Symbol("y")) ** k / sp.factorial(k) for k in range(3))
    v = sum(V_[k] * (eps * sp.Symbol("y")) ** k / sp.factorial(k) for k in range(3))

    def at(expr, value):
        return expr.subs(sp.Symbol("y"), value)

    rp, rc, rm = r(x + s), r(x), r(x - s)
    lattice = at(u, rp) * at(v, rc) - at(u, rc) * at(v, rm)
    for sign, survives in ((-1, False), (+1, True)):
        n_r = lattice - U_[1] * V_[0] * eps * (rp - rc) + sign * U_[0] * V_[1] * eps * (rc - rm)
        first_order = sp.expand(n_r).coeff(eps, 1)
        assert (sp.simplify(first_order) != 0) == survives


def test_dispersion_reduces_to_the_paper_near_the_neutral_curve():
    coeffs = linear.dispersion_coefficients()
    assert all(r == 0 for r in linear.paper_dispersion_residuals(coeffs))
    # the exact q^2 coefficient is c0^2/a - D/2, not the printed first-order form
    assert sp.simplify(coeffs[2] - (linear.c0**2 / linear.a - linear.D / 2)) == 0


def test_general_gamma_star_is_the_weighted_harmonic_mean():
    g = generic_traffic()
    weighted = kink.weighted_gamma(g.plus.gamma_single, g.minus.gamma_single, kink.theta_p, kink.theta_m)
    assert sp.simplify(g.gamma_star - weighted) == 0


def test_general_gamma_star_reduces_to_selection_and_result():
    g = generic_traffic()
    special = kink.paper_special_case()
    for th in (kink.theta_p, kink.theta_m):
        assert kink.rationalise(kink.paper_determine(th).subs(special) - kink.paper_selection(th)) == 0
    assert kink.rationalise(g.gamma_star.subs(special) - kink.paper_result()[1]) == 0


def test_ov_model_is_symmetric_with_gamma_five_sixths(derivations):
    """V = 1: beta = 0, theta = +-1/sqrt2, and the general selection gives gamma* = 5/6."""
    c = derivations["ov_bando"].constants
    assert abs(c["BETA"]) < 1e-30
    assert abs(c["THETA_PLUS"] - 1 / mpmath.sqrt(2)) < 1e-30
    assert abs(c["THETA_MINUS"] + 1 / mpmath.sqrt(2)) < 1e-30
    assert abs(c["GAMMA_STAR"] - mpmath.mpf(5) / 6) < 1e-30
    assert abs(c["AMPLITUDE"] - mpmath.sqrt(mpmath.mpf(5) / 2)) < 1e-30
    # eq. (result) at beta = 0 gives 75/132, which the paper itself says misses this case
    assert abs(3 * 25 / 132 - 5 / 6) > 0.2


def test_paper_result_is_wrong_for_another_f0(derivations):
    """For f0 = 1/2, eq. (result) evaluated at the model's beta (from its definition, by mpmath.diff of U and V)
    misses the general gamma* by 0.37 %; the lattice agrees with the general one (test_travelling.py)."""
    from tests.derive.traffic.test_paper_constants import beta_by_definition

    der = derivations["gov_f0_half"]
    b = beta_by_definition(der.U, der.V, float(der.constants["H_C"]))
    assert abs(b - der.constants["BETA"]) < 1e-25
    printed_formula = 3 * (12 * b**2 + 25) / (61 * b**2 + 132)
    assert abs(printed_formula - der.constants["GAMMA_STAR"]) / der.constants["GAMMA_STAR"] > 1e-3


@pytest.mark.parametrize("th", [mpmath.mpf("1.2897187"), mpmath.mpf("-0.3876814"), mpmath.mpf("0.7")])
def test_moment_ratio_identity(th):
    """I_{n+1}/I_n = (2n th^2 + 1)/((2n+1) th^2 + 1), by quadrature."""
    def moment(n):
        return mpmath.quad(lambda x: mpmath.sech(x) ** (1 / th**2 + 2 * n), [-mpmath.inf, 0, mpmath.inf])

    for n in range(3):
        assert abs(moment(n + 1) / moment(n) - (2 * n * th**2 + 1) / ((2 * n + 1) * th**2 + 1)) < 1e-12


def test_order_by_order_dispersion_equals_sympy_series_of_the_exact_root():
    """The fast coefficient recursion is the series expansion of the exact sigma_+ (eq. sigmapm)."""
    sigma_plus, _ = linear.growth_rates()
    series = sp.series(sigma_plus, linear.theta, 0, linear.DISPERSION_ORDER + 1).removeO()
    for j, k in enumerate(linear.dispersion_coefficients()):
        assert sp.simplify(series.coeff(linear.theta, j) - k) == 0, j


def _broken_transport(plus, minus, gstar):
    """The transport check with the adiabatic rate doubled (a factor-2 slip in step 4 of derive.traffic.slow)."""
    from derive.traffic import slow

    g, eps, L = slow.g, slow.eps, slow.L_ring
    rates = slow.transport_rate(plus, minus, gstar)
    alpha = kink.relaxation_prefactor(kink.theta_p, kink.theta_m)
    wrong = (rates["rate_T"] - 2 * 2 * eps * alpha / (sp.sqrt(g) * L)) * sp.sqrt(g) * L / eps
    return kink.rationalise(sp.expand(wrong).xreplace({g: gstar}))


@pytest.mark.parametrize("broken", ["arithmetic mean", "selection", "asymmetry", "ring force", "transport"])
def test_a_broken_formula_makes_its_identity_non_zero(broken):
    """The exact decisions (derive.core.identity) refuse a wrong formula: each broken variant leaves a non-zero residual
    where the correct one is 0 (test_every_symbolic_identity_holds)."""
    from derive.core.identity import rational_residual
    from derive.traffic import slow

    g = generic_traffic()
    if broken == "arithmetic mean":  # mutant D8: weighted arithmetic instead of harmonic mean
        w_p, w_m = (abs(t) / (1 + t**2) for t in (kink.theta_p, kink.theta_m))
        wrong = (w_p * g.plus.gamma_single + w_m * g.minus.gamma_single) / (w_p + w_m)
        residual = rational_residual(g.gamma_star - wrong)
    elif broken == "selection":  # eq. (selection) with 36 theta^4 for 37
        th = kink.theta_p
        wrong = 8 * kink.beta * th * (3 * th**2 + 1) / (36 * th**4 + 8 * th**2 - 8)
        residual = kink.rationalise(kink.paper_determine(th).subs(kink.paper_special_case()) - wrong)
    elif broken == "asymmetry":  # mutant D9: eq. (asymmetry) with the sign of the constant flipped
        th = sp.Symbol("theta", nonzero=True, real=True)
        residual = rational_residual(kink.steady_residual(sp.tanh(th * kink.z), (2 * th**2 + 1) / (2 * th)))
    elif broken == "ring force":  # the claimed closed form with alpha halved
        force = slow.ring_force(g.plus, g.minus, g.gamma_star)
        residual = rational_residual(force["force"] - force["closed_form"] / 2)
    else:
        residual = _broken_transport(g.plus, g.minus, g.gamma_star)
    assert residual != 0
