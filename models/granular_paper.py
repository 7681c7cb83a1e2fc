"""The granular pipe-flow model of section 4 (eq. 1d_powder) with the paper's functions (eq. 4.1)."""
from sympy import sech, symbols, tanh

h = symbols("h", real=True)
U = tanh(h - 2) + tanh(2)  # the optimal velocity U~ of eq. (1d_powder)
phi = sech(h) ** 2  # soft-core potential
zeta = 2  # drag
description = "Hayakawa & Nakanishi, section 4: U~ = tanh(r - 2) + tanh 2, phi = sech^2 r, zeta = 2."
