# Source: Hayakawa & Nakanishi, eq. (back) with f0 = 1/2 and the OV function clipped at zero speed,
#   U = Max(0, tanh(h - 2) + tanh 1.5) (kink at h = 0.5).
# expect: derive
from sympy import Max, Rational, symbols, tanh

h = symbols("h", positive=True)
U = Max(0, tanh(h - 2) + tanh(Rational(3, 2)))
V = 1 + Rational(1, 2) * (1 - tanh(h - 2))
