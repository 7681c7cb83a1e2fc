# Source: Hayakawa & Nakanishi, eq. (back) with f0 = 1/2 (the shipped gov_f0_half.py), `from sympy import *`
#   style with the float 0.5.
# expect: derive
# same as: ../../../models/gov_f0_half.py
from sympy import *

h = symbols("h", real=True)
f0 = 0.5
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h - 2))
