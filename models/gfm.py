"""The generalized force model (GFM) of Helbing and Tilch as a car-following law F.

D. Helbing and B. Tilch, "Generalized force model of traffic dynamics", Phys. Rev. E 58, 133 (1998),
eqs. (9)-(11):

    x_n'' = [V(h, v) - v] / tau - Theta(-dv) (-dv) / tau' exp(-(h - s(v)) / R'),
    V(h, v) = v0 [1 - exp(-(h - s(v)) / R)],   s(v) = d + T v,

dv = v_{n+1} - v_n (the braking term acts only while the car closes in, -dv > 0). Parameter values
(SI units) of Helbing and Tilch's fit, as restated by Jiang, Wu and Zhu, Phys. Rev. E 64, 017101
(2001): tau = 2.45 s, v0 = 16.8 m/s, R = 5.59 m, tau' = 0.77 s, R' = 98.78 m, d = 1.38 m, T = 0.74 s
(h is the distance s_alpha of the paper). The control is the relaxation time tau.

The law is not smooth: the Heaviside step makes F non-differentiable in dv at dv = 0, the uniform
flow itself. The weakly nonlinear (KdV / mKdV) reduction needs F smooth there, so this model takes
the linear-only path: equilibrium, dispersion relation, string and platoon stability and the neutral
curve, with the slope F_dv at dv = 0 the mean of its two one-sided values (sympy's Heaviside(0) = 1/2).
"""

from sympy import Heaviside, exp, symbols

h, dv, v = symbols("h dv v", real=True)
tau, v0, R, tau_p, R_p, d, T = symbols("tau v0 R tau_p R_p d T", positive=True)

s_v = d + T * v
F = v0 * (1 - exp(-(h - s_v) / R)) / tau - v / tau - Heaviside(-dv) * (-dv) / tau_p * exp(-(h - s_v) / R_p)
parameters = {tau: 2.45, v0: 16.8, R: 5.59, tau_p: 0.77, R_p: 98.78, d: 1.38, T: 0.74}
control = tau

description = "Generalized force model (Helbing, Tilch 1998): non-smooth in dv, linear theory only."
