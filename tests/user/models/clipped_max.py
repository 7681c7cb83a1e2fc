# Source: issue 8: an OV function clipped at zero speed, U = Max(0, tanh(h - 2) + tanh 1) (kink at h = 1,
#   h_c = 2 in the smooth piece); V = 1.
# expect: derive
from sympy import Max, symbols, tanh

h = symbols("h", positive=True)
U = Max(0, tanh(h - 2) + tanh(1))
V = 1
