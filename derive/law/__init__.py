"""The family "law": any car-following law x_n'' = F(h, dv, v; h_back).

F is the acceleration of car n as a function of its headway h = x_{n+1} - x_n, its own speed v, the speed
difference dv = v_{n+1} - v_n and the headway behind it h_back = x_n - x_{n-1}; one parameter, the
model's ``control``, is the parameter of the neutral curve and the critical point. The U, V form of the
paper is the law F = a (U(h) V(h_back) - v) with control a.

``derive`` (:mod:`.derivation`), ``verify`` (:mod:`.verify`), ``render_module`` (:mod:`.emit`),
``render_report`` (:mod:`.report`), ``summary``: the interface of :mod:`derive.families`.
"""

from __future__ import annotations


def derive(model):
    """The law's derivation (:func:`derive.law.derivation.derive_law`)."""
    from .derivation import derive_law

    return derive_law(model)


def verify(der):
    """The VERIFICATION record (:func:`derive.law.verify.verify_law`)."""
    from .verify import verify_law

    return verify_law(der)


def render_module(der, verification):
    """``generated/NAME.py`` (:func:`derive.law.emit.render_module`)."""
    from .emit import render_module as render

    return render(der, verification)


def render_report(der, verification):
    """``generated/NAME.md`` (:func:`derive.law.report.render_report`)."""
    from .report import render_report as render

    return render(der, verification)


def summary(der, verification: dict[str, dict]) -> str:
    """One line of the main results, for the command line."""
    c = der.constants
    if der.critical.kind == "none":
        head = f"no critical point ({der.critical.reason})"
    else:
        head = (f"h_c = {float(c['H_C']):.6g}, {der.model.control}_c = {float(c['CONTROL_C']):.6g}, "
                f"v_c = {float(c['V_C']):.6g} ({der.critical.kind}), c0 = {float(c['C0']):.6g}")
    return f"{head}; {len(verification)} independent checks passed"
