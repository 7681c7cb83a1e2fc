"""What Hayakawa & Nakanishi printed for section 4, for the report's side-by-side column only.

Nothing here feeds a computation: the derivation computes every number itself, and the
report shows these beside the computed values (with the paper's own notes) when a model is
the paper's. The tests carry their own copies of the expected digits.
"""

from __future__ import annotations

import mpmath
import sympy as sp

from ..core.symbols import vanishes_identically
from ..model import H, Model

#: Section 4 values as printed (the text before Fig. 3).
PRINTED: dict[str, tuple[str, str]] = {
    "H_C": ("2", "U~''(h_c) = 0"),
    "T_C": ("3.95798", "T_c = T_n(h_c)"),
}


def is_paper_model(model: Model) -> bool:
    """True when U~, phi and zeta are those of eq. (4.1): tanh(h - 2) + tanh 2, sech^2 h, zeta = 2."""
    fu, fphi = model.functions.get("U"), model.functions.get("phi")
    if fu is None or fphi is None or model.constants.get("zeta") != 2:
        return False
    with mpmath.workdps(40):
        return vanishes_identically(fu - sp.tanh(H - 2) - sp.tanh(2)) and vanishes_identically(fphi - sp.sech(H) ** 2)
