# Source: Hayakawa & Nakanishi, eq. (back), with f0 = Rational(3, 5) (the exact form of gov_f0_decimal.py).
# expect: derive
from sympy import Rational, symbols, tanh

h = symbols("h", real=True)
f0 = Rational(3, 5)
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h - 2))
