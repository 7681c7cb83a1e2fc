"""A parametric traffic model for the tests: the paper's generalized OV model (eq. back) with f0 free."""
from sympy import symbols, tanh

h, f0 = symbols("h f0", positive=True)
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h - 2))
parameters = {f0: 0.5}
parameter_ranges = {f0: (0.2, 0.8)}
