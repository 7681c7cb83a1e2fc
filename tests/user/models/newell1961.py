# Source: Newell, Oper. Res. 9, 209 (1961): U = vmax (1 - exp(-lambda/vmax (h - d))), vmax = 30 m/s,
#   lambda = 0.8 1/s, d = 2 m; V = 1. U is concave everywhere: (UV)'' has no root at any scale.
# expect: refuse: h_range
from sympy import exp, symbols

h = symbols("h", positive=True)
vmax, lam, d = 30.0, 0.8, 2.0
U = vmax * (1 - exp(-lam / vmax * (h - d)))
V = 1
