"""The paper's model (models/gov_paper.py, eq. back) written as a general law: F = a (U(h) V(h_back) - v).

Its law module must reproduce generated/gov_paper.py: CONTROL_C == A_C, H_C, C0, DISPERSION to 1e-12.
"""

from sympy import symbols, tanh

h, v, h_back = symbols("h v h_back", real=True)
a = symbols("a", positive=True)
f0 = 1 / (1 + tanh(2))
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h_back - 2))
F = a * (U * V - v)
parameters = {a: 1.6}
control = a
name = "gov_paper_law"
