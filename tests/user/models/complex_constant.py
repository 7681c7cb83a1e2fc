# Source: common mistake: a complex constant, U = tanh(h - 2) + sqrt(tanh(2) - 1) (the square root of a
#   negative number is imaginary); V = 1.
# expect: refuse: complex
from sympy import sqrt, symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 2) + sqrt(tanh(2) - 1)
V = 1
