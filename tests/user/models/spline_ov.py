# Source: a cubic-spline OV function (the integral of the quadratic B-spline on [0.5, 3.5]: C2, piecewise
#   cubic, rising from 0 to 2), the way tabulated OV data are often interpolated; h_c = 2 in the middle piece.
# expect: derive
from sympy import Piecewise, symbols

h = symbols("h", positive=True)
x = h - 0.5
U = 2 * Piecewise(
    (0, x < 0),
    (x**3 / 6, x < 1),
    ((-2 * x**3 + 9 * x**2 - 9 * x + 3) / 6, x < 2),
    (1 - (3 - x)**3 / 6, x < 3),
    (1, True),
)
V = 1
