# Source: Hayakawa & Nakanishi, section 4: the paper's own granular model with zeta typed as 2.0.
# expect: derive
# same as: ../../../models/granular_paper.py
from sympy import sech, symbols, tanh

h = symbols("h", real=True)
U = tanh(h - 2) + tanh(2)
phi = sech(h) ** 2
zeta = 2.0
