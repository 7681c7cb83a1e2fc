"""What Hayakawa & Nakanishi printed for section 3, for the report's side-by-side column only.

Nothing here feeds a computation: the derivation computes every number itself, and the
report shows these beside the computed values (with the paper's own notes) when a model is
the paper's. The tests carry their own copies of the expected digits.
"""

from __future__ import annotations

import mpmath
import sympy as sp

from ..core.symbols import vanishes_identically
from ..model import H, Model

#: Section 3 values as printed (eqs. cp, result, order, the text after eq. M, Fig. 2 caption).
PRINTED: dict[str, tuple[str, str]] = {
    "H_C": ("1.65343", "eq. (cp): 2 - atanh(1/3)"),
    "A_C": ("1.63866", "eq. (cp): 512 f0^2 / 81"),
    "C0": ("1.20689", "2^6 f0 / 3^3"),
    "BETA": ("0.902037", "3 sqrt3 / (8 sqrt2 f0)"),
    "AMPLITUDE_FACTOR": ("2.25", "6 c0/abs((UV)''') = 9/4"),
    "RHO23": ("-1.5", "-3/2"),
    "RHO32": ("-0.902037", "-beta"),
    "RHO41": ("-0.25", "-1/4"),
    "ETA": ("0.277150", "1/(4 beta)"),
    "THETA_PLUS": ("1.2897187", ""),
    "THETA_MINUS": ("-0.3876814", "Fig. 2 caption; the text prints -0.387814 (docs/paper_notes.md, item 5)"),
    "GAMMA_STAR": ("0.574189", "eq. (result)"),
    "AMPLITUDE": ("1.13663", "eq. (order)"),
}


def is_paper_model(model: Model) -> bool:
    """True when U and V are those of eq. (back) with f0 = 1/(1 + tanh 2)."""
    f0 = 1 / (1 + sp.tanh(2))
    u = sp.tanh(H - 2) + sp.tanh(2)
    v = 1 + f0 * (1 - sp.tanh(H - 2))
    fu, fv = model.functions.get("U"), model.functions.get("V")
    if fu is None or fv is None:
        return False
    with mpmath.workdps(40):
        return vanishes_identically(fu - u) and vanishes_identically(fv - v)
