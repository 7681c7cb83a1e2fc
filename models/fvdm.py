"""The full velocity difference model (FVDM) of Jiang, Wu and Zhu with Helbing and Tilch's optimal velocity.

R. Jiang, Q. Wu, Z. Zhu, "Full velocity difference model for a car-following theory", Phys. Rev. E
64, 017101 (2001), eq. (6):

    x_n'' = kappa [V(h) - v] + lambda dv,   dv = v_{n+1} - v_n,

with the optimal velocity fitted to empirical data by D. Helbing and B. Tilch, "Generalized force
model of traffic dynamics", Phys. Rev. E 58, 133 (1998), eq. (8):

    V(h) = V1 + V2 tanh(C1 (h - lc) - C2),

V1 = 6.75 m/s, V2 = 7.91 m/s, C1 = 0.13 1/m, C2 = 1.57, lc = 5 m (the car length), and Jiang, Wu and
Zhu's kappa = 0.41 1/s, lambda = 0.5 1/s (SI units). The control is the sensitivity kappa.
"""

from sympy import symbols, tanh

h, dv, v = symbols("h dv v", real=True)
kappa, lam, V1, V2, C1, C2, lc = symbols("kappa lambda V1 V2 C1 C2 lc", positive=True)

V = V1 + V2 * tanh(C1 * (h - lc) - C2)
F = kappa * (V - v) + lam * dv
parameters = {kappa: 0.41, lam: 0.5, V1: 6.75, V2: 7.91, C1: 0.13, C2: 1.57, lc: 5}
control = kappa

description = "Full velocity difference model (Jiang, Wu, Zhu 2001) with Helbing-Tilch's V (1998), SI units."
