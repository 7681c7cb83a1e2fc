# Source: issue 8: the cubic smooth step U = Piecewise((0, h < 1), (3 t^2 - 2 t^3, h < 2), (1, True)),
#   t = h - 1: U'' = 6 - 12 t has its root h = 1.5 inside the middle piece; V = 1.
# expect: derive
from sympy import Piecewise, symbols

h = symbols("h", positive=True)
t = h - 1
U = Piecewise((0, h < 1), (3 * t**2 - 2 * t**3, h < 2), (1, True))
V = 1
