"""A parametric granular model for the tests: the paper's section-4 model (eq. 4.1) with the potential scaled by s."""
from sympy import sech, symbols, tanh

h, s = symbols("h s", positive=True)
U = tanh(h - 2) + tanh(2)
phi = s * sech(h) ** 2
zeta = 2
parameters = {s: 1}
parameter_ranges = {s: (0.5, 2)}
