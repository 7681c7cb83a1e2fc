"""Symbolic derivation of Hayakawa & Nakanishi's analysis for any user model, with code generation.

``python -m derive MODEL.py`` loads a model file (:mod:`derive.model`), looks its family up
in :mod:`derive.families` (traffic: :mod:`derive.traffic`; granular: :mod:`derive.granular`),
derives the paper's analysis for it on the shared core (:mod:`derive.core`: generic symbols,
linear theory, critical point, ring-lattice checks), checks every constant independently
(the family's ``verify``) and writes ``generated/NAME.py`` and ``generated/NAME.md``
(:mod:`derive.codegen` and the family's ``emit`` and ``report``).
"""

__version__ = "0.1.0"
