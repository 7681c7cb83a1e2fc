"""The paper's model (models/gov_paper.py, eq. back) written with a relaxation time tau = 1/a: F = (U(h) V(h_back) - v) / tau.

It destabilises as tau grows (CONTROL_SIDE = -1: eps means tau = TAU_C (1 + eps^2)), and must give every kink constant of
generated/gov_paper.py (tau_c (1 + eps^2) and a_c (1 - eps^2) differ at eps^4, beyond the weakly nonlinear chain).
"""

from sympy import symbols, tanh

h, v, h_back = symbols("h v h_back", real=True)
tau = symbols("tau", positive=True)
f0 = 1 / (1 + tanh(2))
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h_back - 2))
F = (U * V - v) / tau
parameters = {tau: 0.625}
control = tau
name = "gov_paper_tau_law"
