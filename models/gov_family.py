"""The paper's family of models: eq. (back) with f0 free (the paper's own f0 is 1/(1 + tanh 2) = 0.5180).

One derivation serves every f0: generated/gov_family.py holds the constants at f0 = 1/2 and a compiled
constants(f0=...) for other values, checked against full derivations at f0 = 0.2 and 0.8.
"""

from sympy import symbols, tanh

h, f0 = symbols("h f0", positive=True)
U = tanh(h - 2) + tanh(2)
V = 1 + f0 * (1 - tanh(h - 2))
parameters = {f0: 0.5}
parameter_ranges = {f0: (0.2, 0.8)}
description = "The generalized OV model of Hayakawa and Nakanishi, eq. (back), as a family in f0."
