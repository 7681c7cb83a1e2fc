# Source: common mistake: the sign of the OV function flipped, U = tanh(2 - h) + tanh 2 (decreasing); V = 1.
# expect: refuse: increasing
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = tanh(2 - h) + tanh(2)
V = 1
