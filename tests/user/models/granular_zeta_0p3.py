# Source: Hayakawa & Nakanishi, section 4 (eq. 1d_powder, functions of eq. 4.1) with the drag zeta = 0.3 (a float).
# expect: derive
from sympy import sech, symbols, tanh

h = symbols("h", real=True)
U = tanh(h - 2) + tanh(2)
phi = sech(h) ** 2
zeta = 0.3
