# Source: Helbing & Tilch, Phys. Rev. E 58, 133 (1998), the OV function fitted there: V(s) = V1 + V2 tanh[C1 (s - lc) - C2],
#   V1 = 6.75 m/s, V2 = 7.91 m/s, C1 = 0.13 1/m, C2 = 1.57, lc = 5 m (SI units, decimals); V = 1.
# expect: derive
# same as: helbing_tilch1998_rational.py
from sympy import symbols, tanh

h = symbols("h", positive=True)
V1, V2, C1, C2, lc = 6.75, 7.91, 0.13, 1.57, 5.0
U = V1 + V2 * tanh(C1 * (h - lc) - C2)
V = 1
