# Source: Orosz, Wilson, Krauskopf, Phys. Rev. E 70, 026207 (2004): V(h) = v0 (h - 1)^3 / (1 + (h - 1)^3) for
#   h > 1 and 0 otherwise (a clipped Hill function); v0 = 1, inflection at h = 1 + 2^(-1/3).
# expect: derive
from sympy import Piecewise, symbols

h = symbols("h", positive=True)
v0 = 1
U = Piecewise((0, h <= 1), (v0 * (h - 1)**3 / (1 + (h - 1)**3), True))
V = 1
