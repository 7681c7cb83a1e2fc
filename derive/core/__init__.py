"""What both families share: generic derivative symbols, the linear theory of eq. (sigmapm),
the critical-point search, the linearised ring lattice and its checks, precision and cache."""
