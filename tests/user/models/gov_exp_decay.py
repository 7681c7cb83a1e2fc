# Source: issue 8: a generalized OV model with an exponential backward factor typed with a decimal,
#   U = tanh(h - 2) + tanh 2, V = exp(-0.1 h).
# expect: derive
from sympy import exp, symbols, tanh

h = symbols("h", real=True)
U = tanh(h - 2) + tanh(2)
V = exp(-0.1 * h)
