# Source: common mistake: numpy's tanh instead of sympy's, U = np.tanh(h - 2) + np.tanh(2); V = 1.
# expect: refuse: use sympy
import numpy as np
from sympy import symbols

h = symbols("h", positive=True)
U = np.tanh(h - 2) + np.tanh(2)
V = 1
