"""TEST FIXTURE, written by hand: a stand-in for a generated law module (the IDM), not derive's output.

It follows the contract of a generated law module (the names and signatures the runtime reads:
MODEL with family "law", PARAMETERS, CONTROL, H_MIN, ``acceleration``, ``acceleration_slopes``,
``equilibrium_speed``, ``string_unstable``, ``growth_rate``, the parameters as trailing ``p_NAME``
arguments) so that the law runtime can be tested before generated/idm.py exists; the tests switch to
the generated module where it is present. The law is the Intelligent Driver Model (Treiber, Hennecke,
Helbing 2000) with Wilson & Ward 2011's Table 1 values:

    F = a [1 - (v/v0)^4 - (s*/(h - l))^2],  s* = s0 + v T - v dv / (2 sqrt(a b)).
"""

import cmath
import math

from numba import njit

MODEL = {"name": "law_idm_fixture", "family": "law", "source": "tests/data/law_idm_fixture.py (hand-written fixture)",
         "sha256": "hand-written test fixture (not derived)",
         # F as derive's MODEL records it (str of the sympy expression): the law stepper reads whether F has h_back
         "functions": {"F": "a*(1 - v**4/v0**4 - (s0 + T*v - dv*v/(2*sqrt(a*b)))**2/(h - l)**2)"},
         "parameters": {"a": 0.73, "b": 1.67, "v0": 33.3, "T": 1.6, "s0": 2.0, "l": 5.0}, "control": "a"}
PARAMETERS = dict(MODEL["parameters"])
PARAMETER_RANGES = {}
CONTROL = "a"
FAST = {"nsz", "arcp", "contract", "afn"}  # derive's fast-math flags (the runtime's stepper imports them)
H_MIN = 5.0  # l: F is singular at h = l
# the flags and inlining of derive's kernels (a generated module's acceleration is inlined into the stepper's pass)
FAST = {"nsz", "arcp", "contract", "afn"}


@njit(cache=True, fastmath=FAST, error_model="numpy", inline="always")
def acceleration(h, dv, v, h_back, p_a, p_b, p_v0, p_T, p_s0, p_l):
    star = p_s0 + v * p_T - v * dv / (2.0 * math.sqrt(p_a * p_b))
    q = v / p_v0
    r = star / (h - p_l)
    return p_a * (1.0 - q * q * q * q - r * r)


@njit(cache=True)
def acceleration_slopes(h, dv, v, h_back, p_a, p_b, p_v0, p_T, p_s0, p_l):
    root = 2.0 * math.sqrt(p_a * p_b)
    star = p_s0 + v * p_T - v * dv / root
    s = h - p_l
    f_h = 2.0 * p_a * star * star / (s * s * s)
    f_dv = 2.0 * p_a * star * v / (root * s * s)
    f_v = -4.0 * p_a * v * v * v / p_v0**4 - 2.0 * p_a * star * (p_T - dv / root) / (s * s)
    return f_h, f_dv, f_v, 0.0


@njit(cache=True)
def equilibrium_speed(h, p_a, p_b, p_v0, p_T, p_s0, p_l):
    """V_e(h) by bisection on [0, v0] (F(h, 0, v) decreases in v); nan where there is no positive one
    (h <= s0 + l: F(h, 0, 0) <= 0)."""
    if not acceleration(h, 0.0, 0.0, h, p_a, p_b, p_v0, p_T, p_s0, p_l) > 0.0 or not h > p_l:
        return math.nan
    lo, hi = 0.0, p_v0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if acceleration(h, 0.0, mid, h, p_a, p_b, p_v0, p_T, p_s0, p_l) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def linear_coefficients(h, p_a, p_b, p_v0, p_T, p_s0, p_l):
    v = equilibrium_speed(h, p_a, p_b, p_v0, p_T, p_s0, p_l)
    return acceleration_slopes(h, 0.0, v, h, p_a, p_b, p_v0, p_T, p_s0, p_l)


@njit(cache=True)
def string_unstable(h, p_a, p_b, p_v0, p_T, p_s0, p_l):
    """Wilson & Ward 2011: unstable iff F_h > F_v^2/2 - F_dv F_v."""
    f_h, f_dv, f_v, _ = linear_coefficients(h, p_a, p_b, p_v0, p_T, p_s0, p_l)
    return f_h > 0.5 * f_v * f_v - f_dv * f_v


@njit(cache=True)
def growth_rate(theta, h, p_a, p_b, p_v0, p_T, p_s0, p_l):
    """max Re lambda of lambda^2 = F_h (z - 1) + F_hb (1 - 1/z) + lambda (F_v + F_dv (z - 1)), z = e^(i theta)."""
    f_h, f_dv, f_v, f_hb = linear_coefficients(h, p_a, p_b, p_v0, p_T, p_s0, p_l)
    z = cmath.exp(1j * theta)
    b = f_v + f_dv * (z - 1.0)
    c = f_h * (z - 1.0) + f_hb * (1.0 - 1.0 / z)
    root = cmath.sqrt(b * b + 4.0 * c)
    return max((0.5 * (b + root)).real, (0.5 * (b - root)).real)
