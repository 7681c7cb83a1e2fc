# Source: issue 8: an OV function capped by a speed limit, U = Min(tanh(h - 2) + tanh 2, 1.8) (kink near
#   h = 3.21, h_c = 2 in the smooth piece); V = 1.
# expect: derive
from sympy import Min, symbols, tanh

h = symbols("h", positive=True)
U = Min(tanh(h - 2) + tanh(2), 1.8)
V = 1
