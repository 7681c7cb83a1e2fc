# Source: issue 8: an OV function switched on by a Heaviside factor (cars stop below h = 0.5),
#   U = (tanh(h - 2) + tanh 2) Heaviside(h - 0.5); V = 1.
# expect: derive
from sympy import Heaviside, symbols, tanh

h = symbols("h", positive=True)
U = (tanh(h - 2) + tanh(2)) * Heaviside(h - 0.5)
V = 1
