# Source: a granular pipe flow (eq. 1d_powder) written with a mix of Rationals and floats:
#   U~ = (tanh(2h - 3) + tanh 3)/2, phi = 0.5/(1 + h^2) (a soft core), zeta = Rational(5, 2).
# expect: derive
from sympy import Rational, symbols, tanh

h = symbols("h", positive=True)
U = Rational(1, 2) * (tanh(2 * h - 3) + tanh(3))
phi = 0.5 / (1 + h**2)
zeta = Rational(5, 2)
