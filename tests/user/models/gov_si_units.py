# Source: Hayakawa & Nakanishi, eq. (back) written in SI units: the fitted OV function of Bando et al.,
#   J. Phys. I France 5, 1389 (1995), 16.8 [tanh(0.086 (h - 25)) + 0.913] m/s, with the backward factor
#   V = 1 + 0.3 (1 - tanh(0.086 (h - 25))).
# expect: derive
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = 16.8 * (tanh(0.086 * (h - 25)) + 0.913)
V = 1 + 0.3 * (1 - tanh(0.086 * (h - 25)))
