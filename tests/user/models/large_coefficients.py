# Source: a steep OV function with large coefficients, U = 5000 [tanh(20 (h - 2)) + tanh 40] (c0 = 1e5); V = 1.
# expect: derive
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = 5000 * (tanh(20 * (h - 2)) + tanh(40))
V = 1
