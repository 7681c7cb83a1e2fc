"""A steep term in a law: exp(-h/1e-4), a hard-core repulsion added to Bando's OV function.

sympy writes exp(-10^4 h) as 1/exp(10^4 h) and exp(10^4 h) as exp(h)**10000. Before, the reduced uniform
acceleration G was multiplied through by exp(10^4 h) and overflowed beyond h = 0.07 (the free-flow branch ended
there, the real critical point h = 2 was never seen, and an inflection of the repulsion at h = 0.002, the neutral
curve's smallest value, was reported instead), and ``factor`` of the closed neutral curve, a polynomial of degree 10^4
in exp(h), never finished. derive.core.identity.in_atoms names such atoms before sympy's rational-function algebra.
"""

from __future__ import annotations

import sympy as sp

from derive.law.derivation import derive_law
from derive.model import load_model
from runtime.core.loader import load_generated
from tests.conftest import ROOT

HEAD = 'from sympy import exp, symbols, tanh\nh, dv, v = symbols("h dv v", real=True)\na = symbols("a", positive=True)\n'


def test_a_steep_repulsion_leaves_bandos_critical_point(tmp_path):
    """exp(-2 10^4) is far below double precision at h = 2: the critical point and the kink constants are the OV
    model's (generated/ov_bando.py, derived through the U, V path) to 1e-12, and the derivation ends."""
    path = tmp_path / "steep_ov.py"
    path.write_text(HEAD + "F = a * (tanh(h - 2) + tanh(2) - exp(-h / 1e-4) - v)\nparameters = {a: 1}\ncontrol = a\n")
    der = derive_law(load_model(path))
    ov = load_generated(ROOT / "generated" / "ov_bando.py")
    assert der.critical.kind == "inflection" and der.reduction_kind == "mKdV"
    # and the generated kernels: their closed V_e and neutral curve were exp(10^4 h) * exp(-10^4 h), nan beyond h = 0.07
    from tests.support.laws import derived

    mod = derived(tmp_path, "steep_ov_module", path.read_text())
    assert abs(mod.equilibrium_speed(2.0, 1.0) - float(sp.tanh(2))) < 1e-15  # tanh(0) + tanh(2)
    assert abs(mod.neutral_curve(2.0, 1.0) - ov.A_C) < 1e-12 and abs(mod.constants()["H_C"] - ov.H_C) < 1e-12
    assert abs(der.critical.h - ov.H_C) <= 1e-12 * ov.H_C
    assert abs(der.critical.p - ov.A_C) <= 1e-12 * ov.A_C
    got = {"C0": der.constants["C0"], **der.reduction.constants}
    for name in ("C0", "BETA", "GAMMA_STAR", "AMPLITUDE"):
        assert abs(got[name] - getattr(ov, name)) <= 1e-12 * max(1, abs(getattr(ov, name))), name


def test_a_steep_v_e_without_critical_point_passes_its_records_checks(tmp_path, capsys):
    """V_e = 1 - exp(-h/1e-4): no critical point, and the linear constants sit at the steepest V_e, where V_e' = 1e4
    >> |F_v| = 1 puts the long-wave series' radius near theta = 1e-4; the record's dispersion check at theta = 1e-3,
    beyond it, failed (exit 3, residual 1.8e4); now at theta = radius / 250."""
    from derive.cli import main

    path = tmp_path / "steep_ve.py"
    path.write_text(HEAD + "F = a * (1 - exp(-h / 1e-4) - v)\nparameters = {a: 1}\ncontrol = a\n")
    assert main([str(path), "--out", str(tmp_path / "gen")]) == 0, capsys.readouterr().err
    mod = load_generated(tmp_path / "gen" / "steep_ve.py")
    check = next(c for name, c in mod.VERIFICATION.items() if name.startswith("DISPERSION"))
    assert check["residual"] <= 1e-9 and mod.CRITICAL_KIND == "none"
