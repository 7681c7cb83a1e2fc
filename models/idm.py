"""The Intelligent Driver Model (IDM) of Treiber, Hennecke and Helbing as a car-following law F.

M. Treiber, A. Hennecke, D. Helbing, "Congested traffic states in empirical observations and
microscopic simulations", Phys. Rev. E 62, 1805 (2000), eqs. (2)-(3):

    x_n'' = a [1 - (v / v0)^delta - (s*(v, dv) / s)^2],   s*(v, dv) = s0 + v T - v dv / (2 sqrt(a b)),

with the gap s = h - l (headway minus the car length), dv = v_{n+1} - v_n (the approach rate of
the paper is -dv) and delta = 4. Parameter values (SI units) as in Wilson & Ward, "Car-following
models: fifty years of linear stability analysis - a mathematical perspective", Transportation
Planning and Technology 34, 3 (2011), Table 1 (the THH 2000 highway values with l = 5 m):
a = 0.73 m/s^2, b = 1.67 m/s^2, v0 = 33.3 m/s, T = 1.6 s, s0 = 2 m, l = 5 m. The control is the
maximum acceleration a.
"""

from sympy import sqrt, symbols

h, dv, v = symbols("h dv v", real=True)
a, b, v0, T, s0, l = symbols("a b v0 T s0 l", positive=True)  # noqa: E741 (the car length of the sources)

s_star = s0 + v * T - v * dv / (2 * sqrt(a * b))
F = a * (1 - (v / v0) ** 4 - (s_star / (h - l)) ** 2)
parameters = {a: 0.73, b: 1.67, v0: 33.3, T: 1.6, s0: 2, l: 5}
control = a

description = "Intelligent Driver Model (Treiber, Hennecke, Helbing 2000), Wilson & Ward 2011 Table 1 values, SI units."
