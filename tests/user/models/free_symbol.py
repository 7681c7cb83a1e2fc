# Source: common mistake: parameters declared as symbols and never given values,
#   U = vmax (tanh(h - hc) + tanh hc)/2; V = 1.
# expect: refuse: vmax
from sympy import symbols, tanh

h, vmax, hc = symbols("h vmax hc", positive=True)
U = vmax * (tanh(h - hc) + tanh(hc)) / 2
V = 1
