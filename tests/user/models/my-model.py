# Source: common mistake: a file name that is not a Python identifier (my-model.py) and no name = "...".
# expect: refuse: name =
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 2) + tanh(2)
V = 1
