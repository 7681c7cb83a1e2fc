# Source: Bando, Hasebe, Nakayama, Shibata, Sugiyama, Phys. Rev. E 51, 1035 (1995): the OV function
#   V(dx) = tanh(dx - 2) + tanh 2 with V = 1, typed with decimals everywhere (tanh 2 = 0.964027580075817).
# expect: derive
from sympy import symbols, tanh

h = symbols("h")
U = tanh(h - 2.0) + 0.964027580075817
V = 1.0
