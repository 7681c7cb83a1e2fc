"""The exact decision of symbolic identities (derive.core.identity): true ones are 0, false ones are not."""

from __future__ import annotations

import pytest
import sympy as sp

from derive.core.identity import combine, lowest_terms, rational_residual, vanishes

x, y, g = sp.symbols("x y g", positive=True)
t = sp.Symbol("t", real=True)


@pytest.mark.parametrize("expr", [
    (x + y) ** 3 - x**3 - 3 * x**2 * y - 3 * x * y**2 - y**3,
    1 / (x + 1) + 1 / (x - 1) - 2 * x / (x**2 - 1),
    sp.sqrt(g) * sp.sqrt(g) - g,
    g ** sp.Rational(3, 2) / sp.sqrt(g) - g,
    (sp.sqrt(g) + 1) ** 2 - g - 2 * sp.sqrt(g) - 1,  # roots of a symbol: b**(1/2) squared is b
    sp.tanh(t) ** 2 * (1 - sp.tanh(t) ** 2) - sp.tanh(t) ** 2 + sp.tanh(t) ** 4,  # an opaque atom
    (x / (1 + x / y) - x * y / (x + y)) * sp.exp(t),
])
def test_true_identities_are_zero(expr):
    assert rational_residual(expr) == 0
    assert vanishes(expr)


@pytest.mark.parametrize("expr", [
    (x + y) ** 2 - x**2 - y**2,
    1 / (x + 1) - 1 / x,
    sp.sqrt(g) - g,
    sp.tanh(t) ** 2 - 1,  # 1 - tanh^2 = sech^2 is not known to it: refused, never wrongly accepted
    1 / (x + 1) + 1 / (x - 1) - 2 * x / (x**2 + 1),
])
def test_false_identities_are_not(expr):
    assert rational_residual(expr) != 0
    assert not vanishes(expr)


def test_floats_are_refused_rather_than_rounded():
    with pytest.raises(ValueError, match="rational"):
        rational_residual(x - sp.Float("0.1"))


def test_combine_is_the_same_function_in_one_fraction():
    parts = (1 / (x + 1), sp.sqrt(g) / (x - 1), y)
    combined = combine(*parts)
    assert len(sp.fraction(combined)[1].args) <= 3
    point = {x: sp.Rational(3, 7), y: sp.Rational(-5, 2), g: sp.Rational(4, 9)}
    assert sp.nsimplify(combined.subs(point) - sp.Add(*parts).subs(point)) == 0


def test_lowest_terms_has_a_positive_constant_in_the_denominator():
    r = lowest_terms((-3 * x**2 - 1) / (4 * x**3 - 2))
    denominator = sp.fraction(r)[1]
    assert denominator.as_coeff_add()[0] > 0
    assert rational_residual(r - (3 * x**2 + 1) / (2 - 4 * x**3)) == 0
