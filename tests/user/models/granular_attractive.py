# Source: common mistake: the potential's sign flipped (attractive), phi = -sech(h)^2, so phi'' < 0 at h_c
#   and T_c = U~'^2/phi'' < 0.
# expect: refuse: phi''
from sympy import sech, symbols, tanh

h = symbols("h", real=True)
U = tanh(h - 2) + tanh(2)
phi = -sech(h)**2
zeta = 2
