"""The optimal velocity model with relative velocity (OVRV): x_n'' = a [V(h) - v] + b dv.

The optimal velocity model of M. Bando, K. Hasebe, A. Nakayama, A. Shibata, Y. Sugiyama, "Dynamical
model of traffic congestion and numerical simulation", Phys. Rev. E 51, 1035 (1995), with a linear
relative-velocity term b dv (dv = v_{n+1} - v_n), the OVRV form analysed by Wilson & Ward,
"Car-following models: fifty years of linear stability analysis - a mathematical perspective",
Transportation Planning and Technology 34, 3 (2011). V is the Bando-type tanh in SI units of
M. Bando, K. Hasebe, K. Nakanishi, A. Nakayama, "Analysis of optimal velocity model with explicit
delay", Phys. Rev. E 58, 5429 (1998) (the fit of Helbing and Tilch 1998):

    V(h) = V1 + V2 tanh(C1 (h - lc) - C2),  V1 = 6.75 m/s, V2 = 7.91 m/s, C1 = 0.13 1/m, C2 = 1.57, lc = 5 m,

with Bando et al. 1998's sensitivity a = 2.0 1/s. The relative-velocity coefficient b = 0.2 1/s is an
illustrative value (the OVRV literature varies it; it is not from a single source). The control is a.
"""

from sympy import symbols, tanh

h, dv, v = symbols("h dv v", real=True)
a, b, V1, V2, C1, C2, lc = symbols("a b V1 V2 C1 C2 lc", positive=True)

V = V1 + V2 * tanh(C1 * (h - lc) - C2)
F = a * (V - v) + b * dv
parameters = {a: 2.0, b: 0.2, V1: 6.75, V2: 7.91, C1: 0.13, C2: 1.57, lc: 5}
control = a

description = "OV model with relative velocity (OVRV), Bando-type V in SI units (Bando et al. 1998 values)."
