# Source: common mistake: a file name that starts with a digit (2lanes.py) and no name = "...".
# expect: refuse: name =
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 2) + tanh(2)
V = 1 + 0.5 * (1 - tanh(h - 2))
