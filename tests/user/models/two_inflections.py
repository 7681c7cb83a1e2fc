# Source: common mistake: a two-step OV function (two plateaus of speed), U = tanh(h - 2) + tanh(h - 8) + 2,
#   with two qualifying inflections and no h_c_bracket or h_c_guess; V = 1.
# expect: refuse: h_c_bracket
from sympy import symbols, tanh

h = symbols("h", positive=True)
U = tanh(h - 2) + tanh(h - 8) + 2
V = 1
