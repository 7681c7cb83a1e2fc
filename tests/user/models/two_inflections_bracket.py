# Source: the two-step OV function of two_inflections.py with the fix the message asks for: h_c_bracket.
# expect: derive
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 2) + tanh(h - 8) + 2
V = 1
h_c_bracket = (5, 11)
