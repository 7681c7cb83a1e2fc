"""A control that V_e depends on (the FVDM in Helbing-Tilch's C1, Bando's OV in its safety distance hc, the paper's
family in f0): the inflection of V_e is sought on the neutral curve, at p_n(h), not at the default control.

Before, V_e'' was scanned and its root refined at the default control and the record's own check V_e''(h_c) = 0 at
CONTROL_C failed (exit 3; residual 5.55 for the FVDM in C1). Where the string index changes sign more than once in
the control, the neutral curve has several branches: the one bounding the stable end of the control's range is
searched first and, where the flow is stable at both ends and that branch has no critical point, the lower one (the
FVDM in C1: unstable for C1 in a window that opens at C1 = 0.705 / V2 as C1 grows); a law without a critical point on
either says so.
"""

from __future__ import annotations

from types import SimpleNamespace

import mpmath
import pytest

from derive.law import derivation
from derive.law.derivation import derive_law
from derive.model import load_model

HEAD = 'from sympy import symbols, tanh\nh, dv, v, h_back = symbols("h dv v h_back", real=True)\n'
LAWS = {
    # hc_n = h -+ 0.8814 (2 sech^2(h - hc) = a = 1): linear in h, no extremum
    "ov_in_hc": ('a, hc = symbols("a hc", positive=True)\nF = a * (tanh(h - hc) + tanh(hc) - v)\n'
                 "parameters = {a: 1, hc: 2}\ncontrol = hc\n", ["no interior extremum", "several branches"]),
    # the paper's family with a = 3/2 and control f0: V_e = U V falls at the inflection h = 2.75 on the curve
    # (f0_n = 3.29, V_e' = -1.82), and the scan's smallest f0_n (0.043 at h = 2.386) is where the bracket jumps to
    # another root (6.29): no critical point
    "gov_in_f0": ('a, f0 = symbols("a f0", positive=True)\n'
                  "F = a * ((tanh(h - 2) + tanh(2)) * (1 + f0 * (1 - tanh(h_back - 2))) - v)\n"
                  "parameters = {a: 1.5, f0: 0.5}\ncontrol = f0\n",
                  ["has no smooth interior extremum", "is where it jumps to another root of the string index in f0",
                   "several branches"]),
}


@pytest.mark.full  # two searches of the neutral curve each; the default tier has the lower branch of the FVDM in C1
@pytest.mark.parametrize("name", list(LAWS))
def test_a_control_that_moves_v_e_gives_a_critical_point_on_the_curve_or_says_why_not(tmp_path, name):
    body, expected = LAWS[name]
    path = tmp_path / f"{name}.py"
    path.write_text(HEAD + body)
    der = derive_law(load_model(path))
    assert der.critical.kind == "none" and der.reduction_kind == "none"
    for text in expected:
        assert text in der.critical.reason, (text, der.critical.reason)


FVDM_IN_C1 = ('kappa, lam, V1, V2, C1, C2, lc = symbols("kappa lambda V1 V2 C1 C2 lc", positive=True)\n'
              "F = kappa * (V1 + V2 * tanh(C1 * (h - lc) - C2) - v) + lam * dv\n"
              "parameters = {kappa: 0.41, lam: 0.5, V1: 6.75, V2: 7.91, C1: 0.13, C2: 1.57, lc: 5}\ncontrol = C1\n")


def test_the_fvdm_in_c1_has_its_critical_point_on_the_lower_branch(tmp_path):
    """Wilson & Ward: kappa V' > kappa^2/2 + lambda kappa, V' = V2 C1 sech^2(C1 (h - lc) - C2); at V_e's inflection
    C1 (h - lc) = C2 the window of unstable C1 opens at C1_c = (kappa/2 + lambda) / V2 = 0.705 / 7.91, h_c = lc + C2 /
    C1_c, v_c = V1; the flow destabilises as C1 grows (CONTROL_SIDE -1). Before: exit 3, then "no critical point" on the
    upper branch."""
    path = tmp_path / "fvdm_in_C1.py"
    path.write_text(HEAD + FVDM_IN_C1)
    der = derive_law(load_model(path))
    c1_c = mpmath.mpf("0.705") / mpmath.mpf("7.91")
    assert der.critical.kind == "inflection" and der.lower_branch and der.control_side == -1
    assert abs(der.critical.p - c1_c) < 1e-25 and abs(der.critical.h - (5 + mpmath.mpf("1.57") / c1_c)) < 1e-20
    assert abs(der.critical.v - mpmath.mpf("6.75")) < 1e-25 and der.reduction_kind == "mKdV"
    assert "on the lower branch of the neutral curve" in der.critical.reason


@pytest.mark.full
def test_the_fvdm_in_c1_meets_its_mkdv_constants_on_the_lattice(tmp_path):
    """The generated module follows the same branch (neutral_curve(H_C) = CONTROL_C) and its kink constants hold on
    the lattice: A and the wave speed, extrapolated from eps = 1/4, 1/8, 1/16 (eps N = 32). V_e moves with C1, so the
    jam's speed at C1_c (1 + eps^2) is C0 (1 - eps^2 gamma*) + eps^2 C0_SHIFT (measured: A to 1.8e-5, the speed's
    gamma to 3.4e-7)."""
    from tests.runtime.law.test_lattice import _lattice_limits
    from tests.support.laws import derived

    mod = derived(tmp_path, "fvdm_in_C1", HEAD + FVDM_IN_C1)
    p = tuple(mod.PARAMETERS.values())
    assert mod.neutral_curve(mod.H_C, *p) == pytest.approx(mod.CONTROL_C, rel=1e-14)
    assert mod.constants()["CONTROL_C"] == pytest.approx(mod.CONTROL_C, rel=1e-14)
    _, amp, gam = _lattice_limits(mod, 1e-10)
    assert abs(amp / mod.AMPLITUDE - 1) < 1e-4
    assert abs(gam / (mod.GAMMA_STAR - mod.C0_SHIFT / mod.C0) - 1) < 1e-5


def test_the_fvdm_in_its_sensitivity_keeps_its_critical_point():
    """The FVDM in kappa (V_e free of the control): h_c = 5 + 1.57 / 0.13, kappa_c = 2 (V2 C1 - lambda), as shipped."""
    from runtime.core.loader import load_generated
    from tests.conftest import ROOT

    mod = load_generated(ROOT / "generated" / "fvdm.py")
    assert mod.H_C == pytest.approx(5 + 1.57 / 0.13, rel=1e-12)
    assert mod.CONTROL_C == pytest.approx(2 * (7.91 * 0.13 - 0.5), rel=1e-12)


def test_a_critical_point_where_v_e_falls_is_none():
    """_point refuses an extremum of the neutral curve where V_e' < 0 at its control (a control that V_e depends on can
    make V_e fall there): no critical point, the slope named."""
    num = SimpleNamespace(control="f0", index_slope=lambda x, p: mpmath.mpf(-1), ve_derivative=lambda k, x, p: mpmath.mpf(-2),
                          speed=lambda x, p: mpmath.mpf(1))
    got = derivation._point("extremum", num, mpmath.mpf(3), mpmath.mpf("0.5"), "reason")
    assert got.kind == "none" and "is where V_e falls at that f0 (V_e' = -2.0)" in got.reason
    assert got.h != got.h  # nan
