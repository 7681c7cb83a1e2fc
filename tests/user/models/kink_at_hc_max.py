# Source: issue 8: h_c exactly on the kink of a Max: U = Max(tanh(h - 2), 2 tanh(h - 2)) + 2 is tanh(h - 2) + 2
#   below h = 2 and 2 tanh(h - 2) + 2 above; U'' changes sign at the kink, where U' jumps from 1 to 2; V = 1.
# expect: refuse: not smooth | kink
from sympy import Max, symbols, tanh

h = symbols("h", positive=True)
U = Max(tanh(h - 2), 2 * tanh(h - 2)) + 2
V = 1
