# Source: a granular pipe flow (eq. 1d_powder) in SI-like units: headway in mm, U~ = 2.5 [tanh((h - 25)/5) + tanh 5],
#   phi = 100 exp(-h/10), zeta = 0.8 (inflection at h = 25, outside the default h_range).
# expect: derive
from sympy import exp, symbols, tanh

h = symbols("h", positive=True)
U = 2.5 * (tanh((h - 25) / 5) + tanh(5))
phi = 100 * exp(-h / 10)
zeta = 0.8
