"""From derivations to files: the sympy-to-numba printer, the emitted tanh, the shared blocks of
a generated module, Markdown pieces of the reports, and atomic file writing."""
