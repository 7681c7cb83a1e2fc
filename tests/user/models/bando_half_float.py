# Source: Bando et al., Japan J. Indust. Appl. Math. 11, 203 (1994): V(dx) = (vmax/2) [tanh(dx - c) + tanh c],
#   written with Python floats (vmax = 3.0, the 1/2 is the float 0.5, tanh(2.0) is evaluated to a sympy Float).
# expect: derive
from sympy import symbols, tanh

h = symbols("h", real=True)
vmax = 3.0
c = 2.0
U = 1/2 * vmax * (tanh(h - c) + tanh(c))
V = 1
