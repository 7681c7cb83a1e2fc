# Source: Helbing & Tilch, Phys. Rev. E 58, 133 (1998), the OV function fitted there, with the parameters as exact
#   Rationals: V1 = 27/4, V2 = 791/100, C1 = 13/100, C2 = 157/100, lc = 5.
# expect: derive
from sympy import Integer, Rational, symbols, tanh

h = symbols("h", positive=True)
V1, V2, C1, C2, lc = Rational(675, 100), Rational(791, 100), Rational(13, 100), Rational(157, 100), 5
U = V1 + V2 * tanh(C1 * (h - lc) - C2)
V = Integer(1)
