"""The phase diagram's defaults, defined once: the functions of :mod:`runtime.traffic.phase` and its
command line (``python -m runtime phase-diagram``) take them from here.

Importable without numpy, so that the command line shows them in its help without loading the
numerical code. The sweep values are those of the records in docs/phase (200 cars, 6000 time
units per density).
"""

from __future__ import annotations

#: the branch is started from runtime.traffic.travelling at this eps (a = a_c (1 - eps^2)), on BRANCH_N cars
BRANCH_EPS = 0.2
BRANCH_N = 64
#: default drags of the binodal table, in units of a_c
DEFAULT_A_OVER_AC = (0.99, 0.98, 0.96, 0.94, 0.92, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3)
#: the drag of the fundamental diagram, in units of a_c
A_FUNDAMENTAL_OVER_AC = 0.8
#: the eps of the near-critical fit (a = a_c (1 - eps^2))
NEAR_CRITICAL_EPS = (0.05, 0.07, 0.1, 0.14, 0.2)
#: rings are doubled until the plateaus change by less than this
TOL = 1e-12
#: the density sweeps: cars on the ring, run length per density, seed of the up sweep (the down sweep's is SEED + 1)
SWEEP_N_CARS = 200
SWEEP_T_RUN = 6000.0
SWEEP_SEED = 0
