# Source: issue 8 (a rational OV function): U = h^2/(1 + h^2), V = 1; h_c = 1/sqrt(3).
# expect: derive
from sympy import symbols

h = symbols("h", positive=True)
U = h**2 / (1 + h**2)
V = 1
