"""Laws from the literature that the shipped models do not cover, each against a closed-form reference.

Helly's linear model (1959), F = a (h - d - T v) + b dv: V_e = (h - d) / T is linear, and the Wilson & Ward
criterion F_h > F_v^2 / 2 - F_dv F_v does not depend on h: the neutral curve is flat, a_n = 2 (1 - b T) / T^2.

A relaxation to Gipps' (1981) safe speed, F = (V_safe(h, v, v + dv) - v) / tau: V_e linear again.

IDM+ (Schakel, Knoop & van Arem 2012), F = a min(1 - (v/v0)^4, 1 - (s*/s)^2): V_e = min(v0, (s - s0) / T) has a
kink at s = s0 + v0 T, the free branch is stable, and on the congested branch the criterion gives
a_n = x^2 with (T^2 / s) x^2 + (v T / (s sqrt(b))) x - 1 = 0. It said "internal error: NameError: DiracDelta"
(differentiating its Min twice), then took 90 s folding Piecewise forms, then put a spurious inflection at
rounding-level V_e'' and H_MIN = 0 (its (s*/s)^2 hides in the Min).

The IDM with its time gap T as the control: V_e depends on the control (the quartic has no closed form), and the
critical point is the largest T_n(h) of Wilson & Ward's criterion, computed here by mpmath from F alone.
"""

from __future__ import annotations

import mpmath
import pytest
import sympy as sp

from derive.law.variables import derivative, h, v
from tests.support.laws import derived

HELLY = '''from sympy import symbols
h, dv, v = symbols("h dv v", real=True)
a, b, d, T = symbols("a b d T", positive=True)
F = a * (h - d - T * v) + b * dv
parameters = {a: 0.5, b: 0.3, d: 5.0, T: 1.2}
control = a
'''

IDM_PLUS = '''from sympy import Min, sqrt, symbols
h, dv, v = symbols("h dv v", real=True)
a, b, v0, T, s0, l = symbols("a b v0 T s0 l", positive=True)
s = h - l
s_star = s0 + v * T - v * dv / (2 * sqrt(a * b))
F = a * Min(1 - (v / v0) ** 4, 1 - (s_star / s) ** 2)
parameters = {a: 1.0, b: 1.5, v0: 33.3, T: 1.2, s0: 2.0, l: 5.0}
control = a
'''


GIPPS = '''from sympy import sqrt, symbols
h, dv, v = symbols("h dv v", real=True)
tau, b, l, t_r, b_hat = symbols("tau b l t_r b_hat", positive=True)
v_lead = v + dv
V_safe = -b * t_r + sqrt(b**2 * t_r**2 + b * (2 * (h - l) - v * t_r + v_lead**2 / b_hat))
F = (V_safe - v) / tau
parameters = {tau: 0.8, b: 3.0, l: 6.5, t_r: 0.67, b_hat: 3.0}
control = tau
'''


IDM_T = '''from sympy import sqrt, symbols
h, dv, v = symbols("h dv v", real=True)
a, b, v0, T, s0, l = symbols("a b v0 T s0 l", positive=True)
s_star = s0 + v * T - v * dv / (2 * sqrt(a * b))
F = a * (1 - (v / v0) ** 4 - (s_star / (h - l)) ** 2)
parameters = {a: 0.73, b: 1.67, v0: 33.3, T: 1.6, s0: 2.0, l: 5.0}
control = T
'''


def test_a_step_differentiated_twice_leaves_no_dirac_delta():
    second = derivative(derivative(sp.Min(h, v**2), v), v)
    assert not second.has(sp.DiracDelta)
    assert sp.lambdify((h, v), second, "numpy")(3.0, 1.0) == 2.0  # the v^2 piece, away from the switch


def test_hellys_neutral_curve_is_flat_and_named_so(tmp_path):
    mod = derived(tmp_path, "helly", HELLY)
    p = mod.PARAMETERS
    a_n = 2 * (1 - p["b"] * p["T"]) / p["T"] ** 2
    for x in (6.0, 20.0, 300.0):
        assert float(mod.neutral_curve(x, *p.values())) == pytest.approx(a_n, rel=1e-12)
    assert mod.CRITICAL_KIND == "none" and f"the neutral curve is flat: a_n = {a_n:.6g}" in mod.CRITICAL_REASON
    assert mod.REDUCTION == "none"


@pytest.mark.full
def test_idm_plus_is_derived_with_its_singular_headway_and_no_spurious_critical_point(tmp_path):
    import re

    mod = derived(tmp_path, "idm_plus", IDM_PLUS)
    p = mod.PARAMETERS
    assert mod.H_MIN == pytest.approx(p["l"], abs=1e-12)
    assert mod.REDUCTION == "none" and "Min" in mod.REDUCTION_REASON
    # no critical point: the neutral curve grows up to the kink of V_e, where the (stable) free branch begins
    assert mod.CRITICAL_KIND == "none"
    h_top = float(re.search(r"is at h = ([0-9.]+)", mod.CRITICAL_REASON).group(1))
    assert h_top == pytest.approx(p["l"] + p["s0"] + p["v0"] * p["T"], abs=0.5)
    for x in (12.0, 20.0, 40.0):
        s = mpmath.mpf(x) - p["l"]
        speed = (s - p["s0"]) / p["T"]
        assert float(mod.equilibrium_speed(x, *p.values())) == pytest.approx(float(speed), rel=1e-12)
        lin, quad = speed * p["T"] / (s * mpmath.sqrt(p["b"])), p["T"] ** 2 / s
        root = (-lin + mpmath.sqrt(lin**2 + 4 * quad)) / (2 * quad)
        assert float(mod.neutral_curve(x, *p.values())) == pytest.approx(float(root**2), rel=1e-10)
    assert float(mod.equilibrium_speed(60.0, *p.values())) == pytest.approx(p["v0"], rel=1e-12)


def test_a_relaxation_to_gipps_safe_speed_has_its_linear_constants_on_the_branch(tmp_path):
    """F = (V_safe(h, v, v + dv) - v) / tau with b_hat = b: V_e = 2 (h - l) / (3 t_r), linear, so every headway is
    "the steepest"; derive took h = 8.9e7 m, where F_h and F_v vanish, and its own dispersion check failed
    (residual 2.9e16). Now the linear constants hold at the first headway of the branch."""
    mod = derived(tmp_path, "gipps", GIPPS)
    p = mod.PARAMETERS
    for x in (8.0, 30.0, 90.0):
        assert float(mod.equilibrium_speed(x, *p.values())) == pytest.approx(2 * (x - p["l"]) / (3 * p["t_r"]), rel=1e-12)
    assert mod.C0 == pytest.approx(2 / (3 * p["t_r"]), rel=1e-12)
    assert mod.H_LINEAR < 10.0 and mod.CRITICAL_KIND == "none"


SMOOTH_GIPPS = '''from sympy import Rational, sqrt, symbols
h, dv, v = symbols("h dv v", real=True)
tau, b, T, l, v0 = symbols("tau b T l v0", positive=True)
V_s = -b * T + sqrt(b**2 * T**2 + (v + dv)**2 + 2 * b * (h - l))
W = (V_s**-4 + v0**-4) ** -Rational(1, 4)
F = (W - v) / tau
parameters = {tau: 1.0, b: 3.0, T: 1.0, l: 6.5, v0: 30.0}
control = tau
h_range = (7.0, 300.0)
'''


def test_a_smooth_cap_on_gipps_safe_speed_derives_in_seconds(tmp_path):
    """Gipps' safe speed V_s capped smoothly at v0, W = (V_s^-4 + v0^-4)^(-1/4), F = (W - v) / tau: derive never
    finished (sympy's expand of S in sqrt(tau), then a Poly over its coefficients' atoms, then solve of the denominator
    V_s = 0 for a singular headway that moves with v). Wilson & Ward in mpmath: tau_n = ((W_v - 1)^2/2 - W_dv (W_v - 1))
    / W_h (F_x = W_x / tau); the flow destabilises as tau grows past tau_n, which rises along the branch."""
    mod = derived(tmp_path, "smooth_gipps", SMOOTH_GIPPS)
    p = mod.PARAMETERS
    with mpmath.workdps(30):
        def W(x, u, w):
            V_s = -p["b"] * p["T"] + mpmath.sqrt(p["b"] ** 2 * p["T"] ** 2 + (u + w) ** 2 + 2 * p["b"] * (x - p["l"]))
            return (V_s**-4 + mpmath.mpf(p["v0"]) ** -4) ** (-mpmath.mpf(1) / 4)

        for x in (7.5, 20.0, 150.0):
            x = mpmath.mpf(x)
            speed = mpmath.findroot(lambda u, x=x: W(x, u, 0) - u, 5)
            w_h = mpmath.diff(lambda y, u=speed: W(y, u, 0), x)
            w_v = mpmath.diff(lambda u, x=x: W(x, u, 0), speed)
            w_dv = mpmath.diff(lambda w, x=x, u=speed: W(x, u, w), 0)
            tau_n = ((w_v - 1) ** 2 / 2 - w_dv * (w_v - 1)) / w_h
            assert float(mod.equilibrium_speed(float(x), *p.values())) == pytest.approx(float(speed), rel=1e-12)
            assert float(mod.neutral_curve(float(x), *p.values())) == pytest.approx(float(tau_n), rel=1e-10)
    assert mod.H_MIN == 0.0 and mod.CRITICAL_KIND == "none" and "an end of the branch" in mod.CRITICAL_REASON


@pytest.mark.full
def test_the_idm_in_its_time_gap_has_the_largest_neutral_time_gap_of_wilson_and_wards_criterion(tmp_path):
    """T_n(h): F_h = F_v^2 / 2 - F_dv F_v at V_e(h; T), each root found by mpmath from F (numerical derivatives);
    T_c is its maximum over h (the flow is unstable for T below T_n: CONTROL_SIDE +1), KdV there (no inflection)."""
    mod = derived(tmp_path, "idm_T", IDM_T)
    p = {k: mpmath.mpf(x) for k, x in mod.PARAMETERS.items()}

    def F(x, dv_, speed, T):
        s_star = p["s0"] + speed * T - speed * dv_ / (2 * mpmath.sqrt(p["a"] * p["b"]))
        return p["a"] * (1 - (speed / p["v0"]) ** 4 - (s_star / (x - p["l"])) ** 2)

    def criterion(x, T):
        speed = mpmath.findroot(lambda u: F(x, 0, u, T), 10)
        f_h = mpmath.diff(lambda y: F(y, 0, speed, T), x)
        f_dv = mpmath.diff(lambda y: F(x, y, speed, T), 0)
        f_v = mpmath.diff(lambda y: F(x, 0, y, T), speed)
        return f_h - (f_v**2 / 2 - f_dv * f_v)

    def t_n(x, guess=5):
        return mpmath.findroot(lambda T: criterion(x, T), guess)

    with mpmath.workdps(30):
        x_c = mpmath.findroot(lambda x: mpmath.diff(t_n, x), mod.H_C)
        t_c = t_n(x_c)
    assert mod.CONTROL_SIDE == 1 and mod.REDUCTION == "KdV" and mod.CRITICAL_KIND == "extremum"
    assert mod.H_C == pytest.approx(float(x_c), rel=1e-8) and mod.CONTROL_C == pytest.approx(float(t_c), rel=1e-12)
    values = list(mod.PARAMETERS.values())
    for x in (60.0, 80.0):
        assert float(mod.neutral_curve(x, *values)) == pytest.approx(float(t_n(x)), rel=1e-10)
    # the compiled constants(**values) away from the defaults: at a = 1 the neutral curve has no value at the default
    # H_C (89.8 m), where the search for the critical point started and gave up (H_C = CONTROL_C = nan)
    p["a"] = mpmath.mpf(1)
    at_1 = [1.0 if k == "a" else x for k, x in mod.PARAMETERS.items()]
    assert float(mod.neutral_curve(mod.H_C, *at_1)) != float(mod.neutral_curve(mod.H_C, *at_1))  # nan
    with mpmath.workdps(30):
        x_1 = mpmath.findroot(lambda x: mpmath.diff(lambda y: t_n(y, 3), x), 45)
        t_1 = t_n(x_1, 3)
    got = mod.constants(a=1.0)
    assert got["H_C"] == pytest.approx(float(x_1), rel=1e-8) and got["CONTROL_C"] == pytest.approx(float(t_1), rel=1e-12)
