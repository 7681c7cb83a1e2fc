"""Symbolic derivation of Hayakawa & Nakanishi's analysis for any user model, with code generation.

``python -m derive MODEL.py`` loads a model file (:mod:`derive.model`), looks its family up
in :mod:`derive.families` (traffic: :mod:`derive.traffic`; granular: :mod:`derive.granular`),
derives the paper's analysis for it on the shared core (:mod:`derive.core`: generic symbols,
linear theory, critical point, ring-lattice checks), checks every constant independently
(the family's ``verify``) and writes ``generated/NAME.py`` and ``generated/NAME.md``
(:mod:`derive.codegen` and the family's ``emit`` and ``report``).
"""

import os

# The derivation's linear algebra is on small matrices (128 x 128 ring eigenvalues), where a
# threaded BLAS is slower (30x on a busy 2-core machine) and its results vary in the last
# bits from run to run; one thread makes VERIFICATION reproducible. Set before numpy loads;
# a value the user exported wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
