# Source: Hayakawa & Nakanishi, eq. (back), with the decimal f0 = 0.6 typed in: V = 1 + 0.6 (1 - tanh(h - 2)).
# expect: derive
# same as: gov_f0_rational.py
from sympy import symbols, tanh

h = symbols("h", real=True)
U = tanh(h - 2) + tanh(2)
V = 1 + 0.6 * (1 - tanh(h - 2))
