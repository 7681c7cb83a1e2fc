# Source: a granular pipe flow (eq. 1d_powder) with a 1/h^2 soft-core repulsion, phi = 1/h^2,
#   U~ = tanh(h - 1.5) + tanh 1.5, zeta = 2.
# expect: derive
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 1.5) + tanh(1.5)
phi = 1 / h**2
zeta = 2
