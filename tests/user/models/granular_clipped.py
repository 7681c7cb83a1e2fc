# Source: issue 8: a granular model with an optimal velocity clipped at zero, U~ = Max(0, tanh(h - 2) + tanh 1),
#   phi = sech(h)^2, zeta = 2.
# expect: derive
from sympy import Max, sech, symbols, tanh

h = symbols("h", positive=True)
U = Max(0, tanh(h - 2) + tanh(1))
phi = sech(h)**2
zeta = 2
