# Source: Hayakawa & Nakanishi, eq. (back), with f0 = 3/5 written in Python (so f0 is the float 0.6).
# expect: derive
# same as: gov_f0_rational.py
from sympy import symbols, tanh

h = symbols("h", real=True)
f0 = 3 / 5
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h - 2))
