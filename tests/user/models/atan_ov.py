# Source: the arctangent variant of the OV function used in place of tanh in many OV studies:
#   U = atan(h - 2) + atan 2, V = 1 (h_c = 2).
# expect: derive
from sympy import atan, symbols

h = symbols("h", real=True)
U = atan(h - 2) + atan(2)
V = 1
