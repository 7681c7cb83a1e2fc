"""The shipped laws FVDM, OVRV and GFM (models/) against closed forms and mpmath oracles written here, and a law in
other units (the IDM in km) giving the same physics scaled.

FVDM / OVRV, F = k (V(h) - v) + m dv with V = V1 + V2 tanh(C1 (h - lc) - C2): V_e = V, F_h = k V', F_dv = m, F_v = -k,
so Wilson & Ward's criterion k V' > k^2/2 + m k gives the neutral curve k_n(h) = 2 (V'(h) - m), whose maximum is at
V's inflection C1 (h - lc) = C2, where the KdV's quadratic coefficient V''/2 vanishes: mKdV.
"""

from __future__ import annotations

import mpmath
import pytest

from derive.law.derivation import derive_law
from derive.model import load_model
from tests.conftest import ROOT, load_generated

V1, V2, C1, C2, LC = 6.75, 7.91, 0.13, 1.57, 5.0


def _v(x):
    return V1 + V2 * mpmath.tanh(C1 * (x - LC) - C2)


def _v_prime(x):
    return V2 * C1 / mpmath.cosh(C1 * (x - LC) - C2) ** 2


@pytest.mark.parametrize(("name", "control", "k", "m_name", "m"), [("fvdm", "kappa", 0.41, "lambda", 0.5),
                                                                   ("ovrv", "a", 2.0, "b", 0.2)])
def test_ov_type_laws_against_wilson_ward_closed_forms(name, control, k, m_name, m):
    mod = load_generated(name)
    assert mod.CONTROL == control and mod.PARAMETERS[control] == k and mod.PARAMETERS[m_name] == m
    assert {key: mod.PARAMETERS[key] for key in ("V1", "V2", "C1", "C2", "lc")} == {"V1": V1, "V2": V2, "C1": C1, "C2": C2,
                                                                                    "lc": LC}
    p = tuple(mod.PARAMETERS.values())
    assert mod.equilibrium_speed(6.0, *p) != mod.equilibrium_speed(6.0, *p)  # V(6) < 0: no positive equilibrium
    for x in (8.0, 12.0, 17.0, 25.0, 40.0):
        assert mod.equilibrium_speed(x, *p) == pytest.approx(float(_v(x)), rel=1e-13)
        k_n = float(2 * (_v_prime(x) - m))  # no neutral curve (nan) where it would be negative: stable for every k
        assert mod.neutral_curve(x, *p) == pytest.approx(k_n if k_n > 0 else float("nan"), rel=1e-12, nan_ok=True)
        assert mod.linear_coefficients(x, *p) == pytest.approx((float(k * _v_prime(x)), m, -k, 0.0), rel=1e-13, abs=1e-15)
        assert bool(mod.string_unstable(x, *p)) == (k * _v_prime(x) > k * k / 2 + m * k)
    assert mod.H_C == pytest.approx(LC + C2 / C1, rel=1e-14)
    assert mod.CONTROL_C == pytest.approx(2 * (V2 * C1 - m), rel=1e-13)
    assert mod.V_C == pytest.approx(V1, rel=1e-14)
    assert mod.REDUCTION == "mKdV" and mod.CRITICAL_KIND == "inflection"
    assert mod.UV3 == pytest.approx(float(mpmath.diff(_v, LC + C2 / C1, 3)), rel=1e-12)
    # the kinks (the values themselves: tests/derive/law/test_reduction.py): the fourth derivative of a tanh vanishes at its
    # inflection, so the pair is symmetric (beta = 0, gamma+ = gamma- = gamma*)
    assert mod.K > 0 and mod.AMPLITUDE > 0 and mod.BETA == 0.0
    assert mod.GAMMA_PLUS == pytest.approx(mod.GAMMA_STAR, rel=1e-12)
    assert mod.GAMMA_MINUS == pytest.approx(mod.GAMMA_STAR, rel=1e-12)
    assert mod.jam_velocity(0.0) == pytest.approx(mod.C0, rel=1e-15)


def test_gfm_is_linear_only_with_the_mean_dv_slope():
    """Helbing & Tilch's GFM: V_e solves v0 (1 - exp(-(h - d - T v)/R)) = v; F_dv at dv = 0 is the mean of its one-sided
    slopes (0 for dv > 0, exp(-(h - s(v))/R')/tau' for dv < 0); no KdV/mKdV (Heaviside)."""
    mod = load_generated("gfm")
    P = mod.PARAMETERS
    assert P == {"tau": 2.45, "v0": 16.8, "R": 5.59, "tau_p": 0.77, "R_p": 98.78, "d": 1.38, "T": 0.74}
    p = tuple(P.values())

    def ve(x):
        return mpmath.findroot(lambda s: P["v0"] * (1 - mpmath.exp(-(x - P["d"] - P["T"] * s) / P["R"])) - s, (0, P["v0"]),
                               solver="anderson")

    for x in (3.0, 10.0, 30.0):
        s = ve(x)
        assert mod.equilibrium_speed(x, *p) == pytest.approx(float(s), rel=1e-12)
        e = mpmath.exp(-(x - P["d"] - P["T"] * s) / P["R"])
        f_h = P["v0"] * e / (P["R"] * P["tau"])
        f_v = -(P["v0"] * P["T"] * e / P["R"] + 1) / P["tau"]
        f_dv = mpmath.exp(-(x - P["d"] - P["T"] * s) / P["R_p"]) / P["tau_p"] / 2
        assert mod.linear_coefficients(x, *p) == pytest.approx((float(f_h), float(f_dv), float(f_v), 0.0), rel=1e-12)
    assert mod.REDUCTION == "none" and "not smooth" in mod.REDUCTION_REASON and "Heaviside" in mod.REDUCTION_REASON
    assert mod.CRITICAL_KIND == "none" and mod.H_C != mod.H_C
    assert not hasattr(mod, "GAMMA_STAR") and mod.KDV == {}


def test_a_law_in_other_units_gives_the_same_physics_scaled(tmp_path):
    """The IDM with lengths in km (time in s): H_C, V_C and CONTROL_C (an acceleration) scale by 1e-3, C0 is unchanged."""
    text = (ROOT / "models" / "idm.py").read_text()
    old = "parameters = {a: 0.73, b: 1.67, v0: 33.3, T: 1.6, s0: 2, l: 5}"
    assert old in text
    model = tmp_path / "idm_km.py"
    model.write_text(text.replace(old, "parameters = {a: 0.00073, b: 0.00167, v0: 0.0333, T: 1.6, s0: 0.002, l: 0.005}"))
    km = derive_law(load_model(model))
    metres = load_generated("idm")
    assert km.reduction_kind == "KdV"
    for name, scale in (("H_C", 1e-3), ("V_C", 1e-3), ("CONTROL_C", 1e-3), ("C0", 1.0), ("H_MIN", 1e-3)):
        value = km.constants.get(name, None) if name != "H_MIN" else km.h_min.xreplace(km.params)
        assert float(value) == pytest.approx(getattr(metres, name) * scale, rel=1e-9), name


@pytest.mark.full
def test_a_control_that_moves_the_equilibrium(tmp_path):
    """The IDM with control T (V_e depends on T): neutral_curve(h) is the largest T at which Wilson & Ward's margin
    changes sign (stable above it), found here on a grid in mpmath; (H_C, CONTROL_C) is its maximum."""
    from derive.cli import main
    from runtime.core.loader import load_generated as load

    text = (ROOT / "models" / "idm.py").read_text().replace("control = a", "control = T")
    model = tmp_path / "idm_t.py"
    model.write_text(text)
    assert main([str(model), "--out", str(tmp_path / "g")]) == 0
    mod = load(tmp_path / "g" / "idm_t.py")
    assert mod.CONTROL == "T" and mod.CRITICAL_KIND == "extremum"
    P = {k: mpmath.mpf(str(val)) for k, val in mod.PARAMETERS.items()}

    def margin(x, t):
        def f(y, dv, s):
            s_star = P["s0"] + s * t - s * dv / (2 * mpmath.sqrt(P["a"] * P["b"]))
            return P["a"] * (1 - (s / P["v0"]) ** 4 - (s_star / (y - P["l"])) ** 2)

        s = mpmath.findroot(lambda w: f(x, 0, w), (mpmath.mpf("1e-20"), P["v0"]), solver="anderson")
        f_h, f_dv = mpmath.diff(lambda y: f(y, 0, s), x), mpmath.diff(lambda y: f(x, y, s), 0)
        f_v = mpmath.diff(lambda w: f(x, 0, w), s)
        return f_h - (f_v**2 / 2 - f_dv * f_v)

    def t_n(x):
        grid = [mpmath.mpf("0.05") * 1.1**k for k in range(60)]
        values = [margin(x, t) for t in grid]
        last = max(i for i in range(len(grid) - 1) if values[i] * values[i + 1] < 0)
        return mpmath.findroot(lambda t: margin(x, t), (grid[last], grid[last + 1]), solver="anderson")

    p = tuple(mod.PARAMETERS.values())
    for x in (20.0, 40.0, float(mod.H_C)):
        assert mod.neutral_curve(x, *p) == pytest.approx(float(t_n(mpmath.mpf(x))), rel=1e-9), x
    for dx in (-5.0, 5.0):
        assert mod.neutral_curve(mod.H_C + dx, *p) < mod.CONTROL_C
    # the report lists each decimal with the rational it was read as (a law's report did not)
    assert "`0.73` -> $\\frac{73}{100}$ (the file)" in (tmp_path / "g" / "idm_t.md").read_text()


@pytest.mark.full  # a full law derivation; the default tier derives laws in test_bad_laws.py and test_theory.py
def test_set_derives_a_law_at_other_values(tmp_path, capsys):
    """python -m derive models/idm.py --set b=2.0: a verified module at b = 2, whose constants equal the shipped
    module's compiled constants(b=2.0)."""
    from derive.cli import main
    from runtime.core.loader import load_generated as load

    assert main([str(ROOT / "models" / "idm.py"), "--set", "b=2.0", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    (path,) = tmp_path.glob("idm_b_*.py")
    fixed, shipped = load(path), load_generated("idm")
    assert fixed.PARAMETERS == {**shipped.PARAMETERS, "b": 2.0}
    there = shipped.constants(b=2.0)
    for name in ("H_C", "CONTROL_C", "V_C", "C0", "F_H", "F_DV", "F_V"):
        assert getattr(fixed, name) == pytest.approx(there[name], rel=1e-9), name
    assert fixed.REDUCTION == "KdV" and fixed.CONTROL_C != shipped.CONTROL_C


def test_set_against_the_declared_sign_is_refused_before_deriving(tmp_path, capsys):
    from derive.cli import main

    for setting, message in (("a=-1", "a = -1 must be positive"), ("T=0", "T = 0 must be positive")):
        # the IDM's symbols are declared positive: a value against the sign is refused before anything is derived
        assert main([str(ROOT / "models" / "idm.py"), "--set", setting, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert message in err and "positive=True" in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "bad").exists()
