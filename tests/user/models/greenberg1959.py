# Source: Greenberg, Oper. Res. 7, 79 (1959): speed c ln(rho_jam/rho) = c ln(h/h_jam) as an OV function,
#   c = 8 m/s, h_jam = 7.5 m; V = 1. Concave everywhere: no inflection, nothing qualifies.
# expect: refuse: h_range
from sympy import log, symbols

h = symbols("h", positive=True)
U = 8.0 * log(h / 7.5)
V = 1
