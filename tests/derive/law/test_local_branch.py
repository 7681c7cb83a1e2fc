"""derive.law.local_branch: F near a state with its non-smooth functions replaced by their branches there, each
against the branch written out by hand; a switch at the state (within SWITCH_RTOL) is named, not replaced."""

from __future__ import annotations

import sympy as sp

from derive.law.local_branch import local_branch

h, dv, v, a = sp.symbols("h dv v a")
AT = {h: sp.Integer(2), dv: sp.Integer(0), v: sp.Rational(3, 4), a: sp.Integer(2)}


def test_each_function_is_replaced_by_its_branch_at_the_state():
    cases = {
        sp.Max(0, sp.tanh(h - 2) + sp.tanh(1)): sp.tanh(h - 2) + sp.tanh(1),  # an OV clipped at 0, switching at h = 1
        sp.Min(h, 3): h,
        sp.Abs(v - 1): 1 - v,
        sp.sign(h - 5): sp.Integer(-1),
        sp.Heaviside(h - sp.Rational(1, 2)): sp.Integer(1),
        sp.floor(h + sp.Rational(1, 2)): sp.Integer(2),
        sp.ceiling(h + sp.Rational(1, 2)): sp.Integer(3),
        sp.Piecewise((0, h < 1), (h - 1, h < 3), (2, True)): h - 1,
        sp.Max(v, sp.Abs(h - 3)): sp.Integer(3) - h,  # nested: the inner Abs first, then the Max of v and 3 - h = 1
    }
    for f, branch in cases.items():
        local = local_branch(a * f - v, AT)
        assert local.at_state == () and sp.simplify(local.expr - (a * branch - v)) == 0, f


def test_a_switch_at_the_state_is_named():
    for f in (sp.Heaviside(-dv), sp.Abs(dv), sp.Max(h, 4 - h), sp.Piecewise((h, h < 2), (2 * h - 2, True)), sp.floor(h),
              sp.Min(v, sp.Rational(3, 4) + sp.Rational(1, 10**14))):  # within SWITCH_RTOL of the state: at it
        local = local_branch(a * f - v, AT)
        assert local.expr is None and local.at_state == (str(f),), f


def test_conditions_and_arguments_that_decide_nothing_at_the_state():
    """And/Or conditions: a relation at the state matters only if it can change the condition (h < 1 is false near
    h = 2, so dv < 0 & h < 1 holds nowhere near it); arguments that are complex, nan or unbound there give no branch;
    Mod and frac take their floor's branch."""
    local = local_branch(a * sp.Piecewise((dv, (dv < 0) & (h < 1)), (0, True)) - v, AT)
    assert local.expr == -v and local.replaced == ("Piecewise",)
    assert local_branch(a * sp.Piecewise((dv, (dv < 0) | (h > 1)), (0, True)) - v, AT).expr == a * dv - v
    assert local_branch(a * sp.Piecewise((dv, (dv < 0) | (h < 1)), (0, True)) - v, AT).expr is None
    for f in (sp.Max(1, sp.sqrt(h - 5)), sp.Max(0, sp.log(h - 5)), sp.Heaviside(1 / (h - 2)),
              sp.Piecewise((h, sp.Symbol("k") < 1), (0, True))):
        assert local_branch(a * f - v, AT).expr is None, f
    assert local_branch(a * sp.Mod(h + sp.Rational(1, 2), 1) - v, AT).expr == a * (h - sp.Rational(3, 2)) - v
    assert local_branch(a * sp.frac(h) - v, AT).expr is None  # frac switches at every integer: h = 2
