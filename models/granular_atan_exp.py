"""A second granular model: an arctangent optimal velocity with c0 = 2 and an exponential potential.

Chosen so that c0 != 1 and zeta != 2: the scaled variables printed after eq. (4) (which hold
only when c0 = 1) and the paper's zeta = 2 both fail here, while the derived ones hold.
"""
from sympy import Rational, atan, exp, symbols

h = symbols("h", real=True)
U = atan(2 * h - 3) + atan(3)  # increasing, inflection (critical point) at h = 3/2, U'(3/2) = 2
phi = exp(-h)  # soft-core repulsion, phi'' > 0
zeta = Rational(3, 2)
description = "U~ = atan(2h - 3) + atan 3, phi = exp(-h), zeta = 3/2 (h_c = 3/2, c0 = 2)."
