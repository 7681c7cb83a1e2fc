"""Helpers the test packages share: the law family's oracle laws (reduction_laws: sympy laws and their critical
points, for derive's reduction tests and the runtime's lattice tests) and its modules (laws: the IDM and the paper's
model as law modules, sealed copies of fixtures for the command line)."""
