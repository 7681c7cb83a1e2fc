# Source: an OV function with the headway in km and the speed in km/s: U = 0.03 [tanh((h - 0.02)/0.005) + tanh 4]
#   (inflection at h = 0.02 km = 20 m, below the default h_range); V = 1.
# expect: derive
from sympy import symbols, tanh

h = symbols("h", positive=True)  # km
U = 0.03 * (tanh((h - 0.02) / 0.005) + tanh(4))  # km/s
V = 1
