"""The variables a law F is written in (one set of sympy symbols for the whole family)."""

import sympy

h, dv, v, h_back = sympy.symbols("h dv v h_back", real=True)

VARIABLES = (h, dv, v, h_back)
"""In the order of every compiled kernel's arguments: acceleration(h, dv, v, h_back, *parameters)."""
