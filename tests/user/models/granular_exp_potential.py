# Source: Hayakawa & Nakanishi, section 4, with the exponential soft-core potential phi = exp(-h) and
#   zeta = 1.5 (a float); U~ = tanh(h - 2) + tanh 2.
# expect: derive
from sympy import exp, symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 2) + tanh(2)
phi = exp(-h)
zeta = 1.5
