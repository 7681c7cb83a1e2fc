# Source: common mistake: U and V written as Python functions with numpy inside (a Python function of h is
#   accepted and called with the symbol; numpy cannot take the symbol).
# expect: refuse: use sympy
import numpy as np


def U(h):
    return np.tanh(h - 2) + np.tanh(2)


def V(h):
    return 1.0
