# Source: Bando et al., J. Phys. I France 5, 1389 (1995): the OV function fitted to
#   car-following data, V(dx) = 16.8 [tanh(0.086 (dx - 25)) + 0.913] m/s, dx in metres (inflection at 25 m).
# expect: derive
from sympy import symbols, tanh

h = symbols("h", positive=True)  # headway in m
U = 16.8 * (tanh(0.086 * (h - 25)) + 0.913)  # m/s
V = 1
