# Source: common mistake: a `from sympy import *` granular file that forgets zeta, so zeta is sympy's
#   Riemann zeta function.
# expect: refuse: define zeta
from sympy import *

h = Symbol("h", real=True)
U = tanh(h - 2) + tanh(2)
phi = sech(h)**2
