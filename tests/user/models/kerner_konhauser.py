# Source: Kerner & Konhauser, Phys. Rev. E 48, R2335 (1993): equilibrium speed
#   V_e(rho) = V0 [1/(1 + exp((rho/rho_max - 0.25)/0.06)) - 3.72e-6], written as a function of the headway
#   h = rho_max/rho (units of 1/rho_max, V0 = 1); V = 1.
# expect: derive
from sympy import exp, symbols

h = symbols("h", positive=True)
U = 1 / (1 + exp((1 / h - 0.25) / 0.06)) - 3.72e-6
V = 1
