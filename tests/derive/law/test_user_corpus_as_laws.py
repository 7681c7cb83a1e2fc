"""The round-2 corpus of U, V model files (tests/user/models) written as laws, F = a (U(h) V(h_back) - v), through the
general path: the same critical point and kink constants as the independent oracle of tests/user/oracle.py (which
reads the U, V file itself), to the corpus's tolerance RTOL = 1e-12.

Clipped, switched and piecewise models among them (Max, Min, Heaviside, Piecewise) are smooth at their critical
state: the reduction expands their active branches there (derive.law.local_branch); the law path called every such F
"not smooth at the uniform flow" (REDUCTION "none"), and a Piecewise F raised internal errors (AttributeError,
KeyError 'ComplexInfinity'). The gov_f0 files' V_e = U V dips by a fraction of a percent at large headways (V
decreasing), within derive.law.equilibrium.FALL_RTOL: accepted, as the traffic family accepts them; two files whose
V_e falls materially (by 1.31 and 0.20, beyond 1 % of the speed it falls from) are refused as laws (issue 19 part 8: V_e
not increasing), though the traffic family takes them (U increasing, V decreasing).
"""

from __future__ import annotations

import mpmath
import pytest

from derive.errors import ModelError
from derive.law.derivation import derive_law
from derive.model import load_model
from tests.tiers import first_in_default
from tests.user import oracle
from tests.user.test_user_models import CORPUS, RTOL

AS_LAW = '''
from sympy import symbols as _symbols, sympify as _sympify
v, h_back = _symbols("v h_back", real=True)
a = _symbols("a", positive=True)
F = a * (_sympify(U) * _sympify(V).subs(h, h_back) - v)
parameters = {**globals().get("parameters", {}), a: 1}
control = a
name = "%s_law"
'''
KEYS = ("H_C", "A_C", "C0", "BETA", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "AMPLITUDE")
#: V_e = U V falls by more than FALL_RTOL of its range on the branch (V decreasing): refused as a law
DECREASING = ("gov_exp_decay.py", "spline_gov.py")
SMOOTH = ("gov_f0_rational.py", "gov_f0_decimal.py", "gov_f0_python_float.py",  # V_e dips within FALL_RTOL
          "atan_ov.py", "bando1995_decimals.py", "bando1995_si_units.py", "bando_half_float.py", "gov_si_units.py",
          "helbing_tilch1998.py", "helbing_tilch1998_rational.py", "kerner_konhauser.py", "large_coefficients.py",
          "rational_hill2.py", "spline_ov.py", "star_import_gov_half.py", "tiny_units.py", "two_inflections_bracket.py")
NON_SMOOTH = ("clipped_max.py", "clipped_gov_max.py", "clipped_heaviside.py", "clipped_min.py", "orosz_hill_clipped.py",
              "piecewise_smoothstep.py")


def as_law(tmp_path, name: str, extra: str = ""):
    path = tmp_path / f"{name[:-3]}_law.py"
    path.write_text((CORPUS / name).read_text(encoding="utf-8") + AS_LAW % name[:-3] + extra, encoding="utf-8")
    return load_model(path)


def test_the_corpus_lists_are_the_corpus():
    """Every traffic file the corpus expects to derive is in one list here (a new file must be placed)."""
    derive = {p.name for p in CORPUS.glob("*.py") if "# expect: derive" in p.read_text(encoding="utf-8")
              and "granular" not in p.name}
    assert derive == {*DECREASING, *SMOOTH, *NON_SMOOTH}


@pytest.mark.parametrize("name", first_in_default(["clipped_max.py", "piecewise_smoothstep.py",
                                                   *(n for n in NON_SMOOTH + SMOOTH
                                                     if n not in ("clipped_max.py", "piecewise_smoothstep.py"))], first=2))
def test_a_uv_model_written_as_a_law_has_the_oracles_constants(tmp_path, name):
    der = derive_law(as_law(tmp_path, name))
    assert der.reduction_kind == "mKdV", der.reduction_reason
    if name in NON_SMOOTH:
        assert "switch away from the critical state" in der.reduction_reason
    law = {"H_C": der.critical.h, "A_C": der.critical.p, "C0": der.constants["C0"], **der.reduction.constants}
    expected = oracle.constants(CORPUS / name)
    bad = {k: (float(law[k]), float(expected[k])) for k in KEYS if k in expected
           if not abs(law[k] - expected[k]) <= RTOL * max(mpmath.mpf(1), abs(expected[k]))}
    assert not bad, bad


@pytest.mark.parametrize("name", first_in_default(DECREASING))
def test_a_uv_model_whose_flux_decreases_is_refused_as_a_law(tmp_path, name):
    with pytest.raises(ModelError, match=r"V_e is not increasing: .* it falls by .* % of the speed it fell from"):
        derive_law(as_law(tmp_path, name))


def test_a_critical_point_on_a_kink_of_v_e_is_no_critical_point(tmp_path):
    """kink_at_hc_max: U' jumps from 1 to 2 at h = 2, where U'' changes sign (the traffic path refuses it). The law path
    failed its own check (V_e''(h_c) = 0: residual 6e43, exit 3); now: no smooth critical point, said so."""
    der = derive_law(as_law(tmp_path, "kink_at_hc_max.py"))
    assert der.critical.kind == "none" and der.reduction_kind == "none"
    assert "at a kink of V_e, h = 2.0 (V_e' jumps from 1.0 to 2.0" in der.critical.reason


def test_a_switch_at_the_critical_state_leaves_no_reduction(tmp_path):
    """kink_at_hc_piecewise: U is C^2 at h = 2 (U' = 1 and U'' = 0 on both sides), so h = 2 is the critical point,
    but its pieces differ from the third derivative on, which the reduction needs."""
    der = derive_law(as_law(tmp_path, "kink_at_hc_piecewise.py"))
    assert der.critical.kind == "inflection" and abs(der.critical.h - 2) < 1e-20 and der.reduction_kind == "none"
    assert "F is not smooth at the uniform flow of the critical point (Piecewise(" in der.reduction_reason


def test_two_inflections_with_one_neutral_value_need_the_model_to_choose(tmp_path):
    """U = tanh(h - 2) + tanh(h - 8) + 2: a_n has equal maxima at h ~ 2 and 8 (by symmetry): refused without
    h_c_bracket or h_c_guess (the law path took one of them silently); with them, the one chosen; a bracket around
    the neutral curve's minimum between them (h = 5) is refused."""
    with pytest.raises(ModelError, match=r"several inflections of V_e qualify as the critical point with the same neutral "
                                         r"value a_n = 2\.0000492 \(h = 2\.0000246, 7\.9999754\); set h_c_bracket"):
        derive_law(as_law(tmp_path, "two_inflections.py"))
    assert abs(derive_law(as_law(tmp_path, "two_inflections.py", "\nh_c_guess = 2.5\n")).critical.h - 2.0000246) < 1e-7
    with pytest.raises(ModelError, match=r"h_c_bracket: the inflection of V_e it selects, h = 5\.0, is a smallest value "
                                         r"of the neutral curve"):
        derive_law(as_law(tmp_path, "two_inflections.py", "\nh_c_bracket = (3, 6)\n"))
    with pytest.raises(ModelError, match=r"h_c_bracket: \(9, 12\) holds none of V_e's inflections"):
        derive_law(as_law(tmp_path, "two_inflections.py", "\nh_c_bracket = (9, 12)\n"))


def test_a_jump_of_v_e_second_derivative_at_the_inflection_is_no_critical_point(tmp_path):
    """V_e = 1 + t +- t^2/5 (t = tanh(h - 2)) on either side of h = 2: V_e' is continuous, V_e'' jumps from 2/5 to -2/5,
    which the inflection scan took for a sign change (and the record's check V_e''(h_c) = 0 failed, exit 3)."""
    path = tmp_path / "c1_kink.py"
    path.write_text('from sympy import Piecewise, symbols, tanh\nh, dv, v = symbols("h dv v", real=True)\n'
                    'a = symbols("a", positive=True)\nt = tanh(h - 2)\n'
                    'F = a * (Piecewise((1 + t + t**2 / 5, h < 2), (1 + t - t**2 / 5, True)) - v)\n'
                    'parameters = {a: 1.5}\ncontrol = a\n')
    der = derive_law(load_model(path))
    assert der.critical.kind == "none" and "V_e'' jumps from 0.4" in der.critical.reason and " to -0.4" in der.critical.reason


def test_an_inflection_off_the_neutral_curves_extremum_has_no_kinks(tmp_path):
    """F_dv = 1.5 - 0.9 e^(-2 (h - 2)) moves a_n = 2 (V_e' - F_dv)'s extremum off V_e's inflection h = 2; h_c_guess = 2
    selects the inflection (the neutral curve is monotone there: not refused), and its gamma* = -3 < 0 gives no kink pair:
    REDUCTION none, said so (an imaginary AMPLITUDE reached the emitter: internal error)."""
    path = tmp_path / "dv_slope.py"
    path.write_text('from sympy import exp, symbols, tanh\nh, dv, v = symbols("h dv v", real=True)\n'
                    'a = symbols("a", positive=True)\n'
                    'F = a * (tanh(h - 2) + tanh(2) - v) + (1.5 - 0.9 * exp(-2 * (h - 2))) * dv\n'
                    'parameters = {a: 1}\ncontrol = a\nh_c_guess = 2\n')
    der = derive_law(load_model(path))
    assert der.critical.kind == "inflection" and abs(der.critical.h - 2) < 1e-20
    assert der.reduction_kind == "none" and "the selected gamma* = -3" in der.reduction_reason


def test_the_record_holds_the_branch_against_f(tmp_path):
    """The VERIFICATION check of the branches the reduction expanded: F itself around the state, and a wrong branch
    (the clipped OV's other Max argument, 0) fails it."""
    import sympy as sp

    from derive.law.verify import _check_branch

    der = derive_law(as_law(tmp_path, "clipped_max.py"))
    name = "REDUCTION: F's branches at the critical state equal F around it"
    assert der.reduction_F != der.F and not der.reduction_F.atoms(sp.Max)
    out: dict = {}
    _check_branch(der, der.reduction_F, out)
    assert out[name]["residual"] == 0
    wrong = der.F.replace(lambda e: isinstance(e, sp.Max), lambda e: sp.Integer(0))
    _check_branch(der, wrong, out)
    assert out[name]["residual"] > 0.1
