"""Bad laws (issue 19 item 8): a one-line error naming the file, the function and the condition; exit 2; nothing
written. Laws without a critical point (unstable at every headway, or stable everywhere) are no error: derive says
which and why in one line and still emits the linear map."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from derive.cli import main
from tests.support.refusals import assert_refused_and_nothing_written
from tests.tiers import first_in_default

HEAD = ("from sympy import symbols, tanh, exp, sqrt\nh, dv, v, h_back = symbols('h dv v h_back', real=True)\n"
        "a = symbols('a', positive=True)\n")
CONTROL = "parameters = {a: 1.5}\ncontrol = a\n"

CASES = {
    "default_against_its_sign": ("b = symbols('b', positive=True)\nF = a * (tanh(h - 2) + tanh(2) - v) + b * dv\n"
                                 "parameters = {a: 1.5, b: -0.5}\ncontrol = a\n",
                                 ["parameters", "the default b = -1/2 must be positive"]),
    "signs_disagree": ("b = symbols('b', positive=True)\nb2 = symbols('b', negative=True)\n"
                       "F = a * (tanh(h - 2) + tanh(2) - v) + b * dv + b2 * dv\nparameters = {a: 1.5, b: 1}\ncontrol = a\n",
                       ["parameters", "b: its symbols declare different signs (negative, positive)"]),
    "no_h": ("F = a * (1 - v)\n" + CONTROL, ["F", "does not depend on h"]),
    "no_v": ("F = a * (tanh(h - 2) - 1)\n" + CONTROL, ["F", "does not depend on v"]),
    "no_equilibrium": ("F = -a * (1 + v + exp(-h))\n" + CONTROL, ["F", "no equilibrium with positive speed"]),
    # Gazis-Herman-Rothery: F = 0 in every uniform flow (it said "no root v > 0", as if F never vanished)
    "every_flow_an_equilibrium": ("F = a * v * dv / h\n" + CONTROL, ["F", "F(h, 0, v, h) = 0 for every headway and speed",
                                                                     "no equilibrium speed V_e(h)"]),
    "several_equilibria": ("F = a * (tanh(h) / 10 - (v - 1) * (v - 2) * (v - 3))\n" + CONTROL,
                           ["F", "several equilibria", "V_e must be unique"]),
    "ve_decreasing": ("F = a * (exp(-h) - v)\n" + CONTROL, ["F", "V_e is not increasing"]),
    # F_v = +a = 1.5: a faster car speeds up (the record's dispersion check failed, exit 3)
    "not_relaxing": ("F = a * (v - tanh(h - 2) - tanh(2))\n" + CONTROL, ["F", "F_v = dF/dv = 1.5 > 0 at the uniform flow",
                                                                     "a car faster than V_e must slow down"]),
    # F_v = -3 a (V - v)^2 = 0 at the equilibrium (a root finder of the record crashed: internal error, exit 70)
    "relaxing_at_zero_rate": ("F = a * (tanh(h - 2) + tanh(2) - v)**3\n" + CONTROL, ["F", "F_v = dF/dv = 0 at the uniform flow",
                                                                                 "is a multiple root of F(h, 0, v, h) = 0 in v"]),
    # V_e constant (F_h = 0 at the uniform flow): ZeroDivisionError, internal error
    "ve_constant": ("F = a * (1 - v) + dv / h\n" + CONTROL, ["F", "V_e does not depend on the headway"]),
    # rises to 2.18, falls to 0.73 by h = 7, then grows without bound (sqrt h): a 66 % fall, small beside V_e's range
    "ve_falls_then_grows": ("F = a * (tanh(h - 2) + tanh(2) - 0.75 * (tanh(3 * (h - 6)) + 1) + 0.1 * sqrt(h) - v)\n"
                            + CONTROL, ["F", "V_e is not increasing", "66 % of the speed it fell from"]),
    "control_missing": ("F = a * (tanh(h - 2) + tanh(2) - v)\nparameters = {a: 1.5}\n", ["control", "not defined"]),
    "control_not_a_parameter": ("F = a * (tanh(h - 2) + tanh(2) - v)\nparameters = {a: 1.5}\ncontrol = 'k'\n",
                                ["control", "k is not a parameter"]),
    "control_without_default": ("k = symbols('k', positive=True)\nF = k * (tanh(h - 2) + tanh(2) - v)\n"
                                "parameters = {}\ncontrol = k\n", ["control", "k has no default"]),
    # the advice was "add it to parameters = {h: value}", which the next run refuses as a variable of the law
    "control_is_a_variable": ("F = a * (tanh(h - 2) + tanh(2) - v)\nparameters = {a: 1.5}\ncontrol = h\n",
                              ["control", "h is a variable of the law (h, dv, v, h_back), not a parameter"]),
    "guess_not_positive": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "h_c_guess = -3\n",
                           ["h_c_guess", "must be a positive headway, got -3"]),
    # a misspelt setting was ignored without a word
    "misspelt_setting": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "h_c_gues = 2\n",
                         ["h_c_gues", "not a setting of a model file: did you mean h_c_guess?"]),
    "misspelt_parameters": ("F = a * (tanh(h - 2) + tanh(2) - v)\nparamters = {a: 2}\ncontrol = a\n",
                            ["paramters", "did you mean parameters?"]),
    # h_min, the car length at which cars collide (a model-file setting of laws)
    "h_min_of_a_variable": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "h_min = h\n",
                            ["h_min", "may depend on the parameters only (a car length), not on h"]),
    "h_min_negative": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "h_min = -1\n",
                       ["h_min", "must be a headway >= 0 at the defaults, got -1"]),
    "h_min_not_a_number": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "h_min = 'five'\n",
                           ["h_min", "must be a number or an expression of the parameters, got 'five'"]),
    "h_min_above_the_flow": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "h_min = 1\n",
                             ["h_min", "= 1 lies above the headway where the law's uniform flow begins"]),
    "h_min_below_the_singularity": ("F = a * (1 - (v / 30)**4 - ((2 + v) / (h - 5))**2)\n" + CONTROL + "h_min = 3\n",
                                    ["h_min", "= 3 lies below the law's singular headway 5, where F is undefined"]),
    "misspelt_h_min": ("F = a * (tanh(h - 2) + tanh(2) - v)\n" + CONTROL + "hmin = 1\n",
                       ["hmin", "did you mean h_min?"]),
    "unknown_symbol": ("k = symbols('k')\nF = a * (tanh(h - k) + tanh(2) - v)\n" + CONTROL, ["F", "unknown symbol(s) k"]),
    "not_an_expression": ("F = 'a * (h - v)'\n" + CONTROL, ["F", "sympy expression"]),
    "variable_as_parameter": ("F = a * (tanh(h - 2) - v)\nparameters = {a: 1.5, h: 2}\ncontrol = a\n",
                              ["parameters", "h is a variable of the law"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_law_is_refused_in_one_line_and_nothing_is_written(tmp_path, capsys, case):
    body, expected = CASES[case]
    assert_refused_and_nothing_written(main, tmp_path, capsys, case, HEAD + body, expected)


NO_CRITICAL = {
    # V_e = h, F_h = 1/2, F_v = -1/2: Wilson & Ward's F_h > F_v^2/2 at every headway, whatever c
    "unstable_everywhere": ("c = symbols('c', positive=True)\nF = (h - v) / 2 + c * (h - v)**3\n"
                            "parameters = {c: 1}\ncontrol = c\n", "string unstable at every headway"),
    # OVRV with b = 5 > max V' = 1: a V' < a^2/2 + 5 a for every a
    "stable_everywhere": ("F = a * (tanh(h - 2) + tanh(2) - v) + 5 * dv\n" + CONTROL, "string stable at every headway"),
}


@pytest.mark.parametrize("case", first_in_default(["unstable_everywhere", "stable_everywhere"]))
def test_law_without_critical_point_says_which_and_keeps_its_linear_map(tmp_path, capsys, case):
    from runtime.core.loader import load_generated

    body, expected = NO_CRITICAL[case]
    model = tmp_path / f"{case}.py"
    model.write_text(HEAD + body)
    out = tmp_path / "generated"
    status = main([str(model), "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert expected in captured.out and "no critical point" in captured.out
    mod = load_generated(out / f"{case}.py")
    assert mod.CRITICAL_KIND == "none" and expected in mod.CRITICAL_REASON and mod.REDUCTION == "none"
    assert mod.H_C != mod.H_C and mod.CONTROL_C != mod.CONTROL_C  # nan
    p = tuple(mod.PARAMETERS.values())
    unstable = case == "unstable_everywhere"
    for x in (1.0, 3.0, 10.0):
        assert bool(mod.string_unstable(x, *p)) == unstable
        assert (mod.growth_rate(0.3, x, *p) > 0) == unstable
        assert mod.neutral_curve(x, *p) != mod.neutral_curve(x, *p)  # nan: no neutral curve


@pytest.mark.full
def test_a_law_without_critical_point_still_runs_on_the_lattice(tmp_path, capsys):
    """The lattice results of such laws (issue 19 part 8): a ring of the law stable at every headway relaxes from its
    perturbation; one of the law unstable at every headway amplifies it (the uniform flow's growth rate, measured on
    the ring's own run)."""
    from runtime import bind
    from runtime.core.loader import load_generated
    from runtime.law.simulate import simulate

    spreads = {}
    for case in ("stable_everywhere", "unstable_everywhere"):
        model = tmp_path / f"{case}.py"
        model.write_text(HEAD + NO_CRITICAL[case][0])
        assert main([str(model), "--out", str(tmp_path / "generated")]) == 0, capsys.readouterr().err
        mod = bind(load_generated(tmp_path / "generated" / f"{case}.py"))
        run = simulate(mod, 32, h=3.0, t_max=40.0, init="perturbed", seed=1)
        spreads[case] = np.asarray(run["h_max"]) - np.asarray(run["h_min"])
    stable, unstable = spreads["stable_everywhere"], spreads["unstable_everywhere"]
    assert stable[-1] < 0.5 * stable[0] and unstable[-1] > 2 * unstable[0]


GAINS = {
    # a gain exp(-v/v0): kept as a factor of G it underflowed at large v, a false second equilibrium ("several
    # equilibria"); a_n = 2 (V' - b) e^(V/v0)
    "speed_gain": ("exp(-v / 10)", lambda vp, ve, x: 2 * (vp - mpmath.mpf("0.1")) * mpmath.exp(ve / 10)),
    # a gain 1/h and exp(-h/50): F_v -> 0 far out on the branch was refused as not relaxing; a_n = 2 h (V' - b) and
    # 2 (V' - b) e^(h/50)
    "inverse_headway_gain": ("1 / h", lambda vp, ve, x: 2 * x * (vp - mpmath.mpf("0.1"))),
    "fading_gain": ("exp(-h / 50)", lambda vp, ve, x: 2 * (vp - mpmath.mpf("0.1")) * mpmath.exp(x / 50)),
}


def test_a_helper_name_near_a_setting_the_file_defines_is_no_misspelling(tmp_path):
    """parameters_si beside parameters, controls beside control, zeta0 and fname (near zeta and name): the file's own
    names; only a near miss of a setting the file lacks is refused."""
    from derive.model import load_model

    path = tmp_path / "helpers.py"
    path.write_text(HEAD + "parameters_si = {a: 1.5}\nparameters = parameters_si\ncontrols = [a]\nzeta0 = 1\nfname = 'x'\n"
                    "F = a * (tanh(h - 2) + tanh(2) - v)\ncontrol = a\n")
    assert load_model(path).control == "a"


@pytest.mark.parametrize("case", first_in_default(list(GAINS)))
def test_a_law_with_a_varying_gain_is_derived(tmp_path, case):
    """F = a g (V(h) - v) + b dv with V = 15 (tanh((h - 25)/10) + tanh(5/2)): Wilson & Ward with the gain a g at the
    uniform flow, critical point at V's inflection h_c = 25 (V' = 3/2, V = 15 tanh(5/2))."""
    from derive.law.derivation import derive_law
    from derive.model import load_model

    gain, a_n = GAINS[case]
    path = tmp_path / f"{case}.py"
    path.write_text(HEAD + "from sympy import Rational\nb = symbols('b', positive=True)\n"
                    f"F = a * {gain} * (15 * (tanh((h - 25) / 10) + tanh(Rational(5, 2))) - v) + b * dv\n"
                    "parameters = {a: 1, b: 0.1}\ncontrol = a\n")
    der = derive_law(load_model(path))
    ve = 15 * mpmath.tanh(mpmath.mpf(5) / 2)
    assert der.critical.kind == "inflection" and abs(der.critical.h - 25) < 1e-20
    assert abs(der.critical.p / a_n(mpmath.mpf(3) / 2, ve, mpmath.mpf(25)) - 1) < 1e-20
