# Source: the cubic-spline OV function of spline_ov.py with the backward factor of Hayakawa & Nakanishi's
#   eq. (back), f0 = 0.5: V = 1 + 0.5 (1 - tanh(h - 2)).
# expect: derive
from sympy import Piecewise, symbols, tanh

h = symbols("h", positive=True)
x = h - 0.5
U = 2 * Piecewise(
    (0, x < 0),
    (x**3 / 6, x < 1),
    ((-2 * x**3 + 9 * x**2 - 9 * x + 3) / 6, x < 2),
    (1 - (3 - x)**3 / 6, x < 3),
    (1, True),
)
V = 1 + 0.5 * (1 - tanh(h - 2))
