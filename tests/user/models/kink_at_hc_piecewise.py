# Source: issue 8: h_c exactly on a joint of a Piecewise: tanh(h - 2) below h = 2 and 2 tanh((h - 2)/2) above
#   (U, U' and U'' = 0 continuous, U''' jumps from -2 to -1/2 at h_c = 2); V = 1.
# expect: refuse: not smooth | kink
from sympy import Piecewise, symbols, tanh

h = symbols("h", positive=True)
U = Piecewise((tanh(h - 2), h < 2), (2 * tanh((h - 2) / 2), True)) + tanh(2)
V = 1
