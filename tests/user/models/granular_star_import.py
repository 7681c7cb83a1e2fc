# Source: the paper's granular model (section 4, eq. 4.1) in the `from sympy import *` style, zeta defined.
# expect: derive
from sympy import *

h = Symbol("h", real=True)
U = tanh(h - 2) + tanh(2)
phi = sech(h)**2
zeta = 2
