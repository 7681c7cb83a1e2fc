"""The family "law": any car-following law x_n'' = F(h, dv, v; h_back).

F is the acceleration of car n as a function of its headway h = x_{n+1} - x_n, its own speed v, the speed
difference dv = v_{n+1} - v_n and the headway behind it h_back = x_n - x_{n-1}; one parameter, the
model's ``control``, is the parameter of the neutral curve and the critical point. The U, V form of the
paper is the law F = a (U(h) V(h_back) - v) with control a.

``derive`` (:mod:`.derivation`), ``verify`` (:mod:`.verify`), ``render_module`` (:mod:`.emit`),
``render_report`` (:mod:`.report`), ``summary``: the interface of :mod:`derive.families`.
"""

from __future__ import annotations

# imported eagerly, as derive.traffic does: a function named like a submodule (verify, verify.py) imported lazily
# would be replaced by the submodule on the package at its first import (the second law of a run then failed)
from .derivation import derive_law as derive
from .emit import render_module
from .report import render_report
from .verify import verify_law as verify


def summary(der, verification: dict[str, dict]) -> str:
    """One line of the main results, for the command line."""
    c = der.constants
    if der.critical.kind == "none":
        head = f"no critical point ({der.critical.reason})"
    else:
        head = (f"h_c = {float(c['H_C']):.6g}, {der.model.control}_c = {float(c['CONTROL_C']):.6g}, "
                f"v_c = {float(c['V_C']):.6g} ({der.critical.kind}), c0 = {float(c['C0']):.6g}")
    return f"{head}; reduction: {der.reduction_kind}; {len(verification)} independent checks passed"


__all__ = ["derive", "render_module", "render_report", "summary", "verify"]
