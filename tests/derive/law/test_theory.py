"""The general law path (derive.law): the paper's model written as F reproduces generated/gov_paper.py, and the
IDM's equilibrium, string stability and critical point agree with oracles computed here in mpmath.

References are independent of derive.law: generated/gov_paper.py (derived through the traffic family's own
chain, derive/traffic), and the IDM of Treiber, Hennecke & Helbing (2000) typed again below with Wilson & Ward's
(2011) criterion "string unstable iff F_h > F_v^2/2 - F_dv F_v", slopes by mpmath.diff and V_e by mpmath.findroot.
"""

from __future__ import annotations

import math
import re

import mpmath
import pytest

from derive.law.derivation import derive_law
from derive.law.emit import KINK_CONSTANTS
from derive.model import load_model
from tests.conftest import ROOT, load_generated
from tests.tiers import first_in_default


def _rel(x, y) -> mpmath.mpf:
    """|x - y| / max(|y|, 1) (zeros compared absolutely)."""
    return abs(mpmath.mpf(x) - mpmath.mpf(y)) / max(abs(mpmath.mpf(y)), 1)


# ---------------------------------------------------------------------------------------------
# the paper's model as a law


@pytest.fixture(scope="module")
def paper_law():
    """A fresh law derivation of tests/data/gov_paper_law.py (F = a (U(h) V(h_back) - v)) with its reduction."""
    return derive_law(load_model(ROOT / "tests" / "data" / "gov_paper_law.py"))


def test_paper_law_reproduces_every_constant_of_gov_paper(paper_law):
    paper = load_generated("gov_paper")
    exact = paper.CONSTANTS_30
    assert paper_law.reduction_kind == "mKdV", paper_law.reduction_reason
    law = {"H_C": paper_law.critical.h, "A_C": paper_law.critical.p, "C0": paper_law.constants["C0"],
           **{n: paper_law.reduction.constants[n] for n in KINK_CONSTANTS if n in exact}}
    assert set(exact) <= set(law), set(exact) - set(law)
    bad = {n: float(_rel(law[n], exact[n])) for n in exact if not _rel(law[n], exact[n]) <= 1e-12}
    assert not bad, bad
    for key, value in paper.C_MN_30.items():
        assert _rel(paper_law.reduction.c_mn[key], value) <= 1e-12, key
    for j, k in enumerate(paper.DISPERSION):
        assert abs(complex(paper_law.reduction.dispersion[j]) - k) <= 1e-12 * max(abs(k), 1), j
    assert paper_law.reduction.constants["K"] == pytest.approx(6**0.5, rel=1e-14)  # the paper's sqrt 6
    assert paper_law.critical.kind == "inflection"


def test_generated_paper_law_module_matches_gov_paper():
    """The emitted module (generated/gov_paper_law.py): its constants, kernels and kink functions against gov_paper's."""
    paper, law = load_generated("gov_paper"), load_generated("gov_paper_law")
    assert law.MODEL["family"] == "law" and law.CONTROL == "a" and law.REDUCTION == "mKdV"
    assert law.CONTROL_C == pytest.approx(paper.A_C, rel=1e-14) and law.H_C == pytest.approx(paper.H_C, rel=1e-14)
    for name in paper.CONSTANTS_30:
        if name not in ("A_C",):
            assert getattr(law, name) == pytest.approx(getattr(paper, name), rel=1e-12, abs=1e-14), name
    p = tuple(law.PARAMETERS.values())
    for x in (1.2, 1.6534, 2.0, 3.0):
        uv = paper.U(x) * paper.V(x)
        assert law.equilibrium_speed(x, *p) == pytest.approx(uv, rel=1e-13)
        assert law.neutral_curve(x, *p) == pytest.approx(paper.neutral_curve(x), rel=1e-12)
        for theta in (0.05, 0.7, 2.5):
            assert law.growth_rate(theta, x, *p) == pytest.approx(paper.growth_rate(theta, law.PARAMETERS["a"], x).real,
                                                                  rel=1e-10, abs=1e-13)
    assert law.jam_velocity(0.1) == pytest.approx(paper.jam_velocity(0.1), rel=1e-13)
    assert law.relaxation_rate(0.1, 200) == pytest.approx(paper.relaxation_rate(0.1, 200), rel=1e-12)
    assert law.kink_headway(3, 0.1, 0, 100) == pytest.approx(paper.kink_headway(3, 0.1, 0, 100), rel=1e-13)
    assert law.coexistence_curve(1.8) == pytest.approx(paper.coexistence_curve(1.8), rel=1e-13)
    assert law.constants()["GAMMA_STAR"] == paper.GAMMA_STAR


# ---------------------------------------------------------------------------------------------
# the IDM against Wilson & Ward (2011), in mpmath

_B, _V0, _T, _S0, _L = (mpmath.mpf(x) for x in ("1.67", "33.3", "1.6", "2", "5"))


def _idm(x, dv, s, a):
    """The IDM (THH 2000 eqs. 2-3, delta = 4) typed again: a [1 - (v/v0)^4 - (s*(v, dv)/(h - l))^2]."""
    s_star = _S0 + s * _T - s * dv / (2 * mpmath.sqrt(a * _B))
    return a * (1 - (s / _V0) ** 4 - (s_star / (x - _L)) ** 2)


def _ve(x):
    """V_e(h): the root in (0, v0) of the IDM in uniform flow (independent of a)."""
    return mpmath.findroot(lambda s: _idm(x, 0, s, 1), (mpmath.mpf("1e-20"), _V0), solver="anderson")


def _slopes(x, a):
    """(F_h, F_dv, F_v) at the uniform flow of headway x, by mpmath.diff of the IDM typed above."""
    x, a = mpmath.mpf(x), mpmath.mpf(a)
    s = _ve(x)
    return (mpmath.diff(lambda y: _idm(y, 0, s, a), x), mpmath.diff(lambda y: _idm(x, y, s, a), 0),
            mpmath.diff(lambda y: _idm(x, 0, y, a), s))


def _ww_margin(x, a):
    """F_h - (F_v^2/2 - F_dv F_v): Wilson & Ward's criterion, string unstable iff > 0."""
    f_h, f_dv, f_v = _slopes(x, a)
    return f_h - (f_v**2 / 2 - f_dv * f_v)


@pytest.fixture(scope="module")
def idm():
    return load_generated("idm")


def test_idm_equilibrium_speed_is_the_root_of_the_law(idm):
    p = tuple(idm.PARAMETERS.values())
    for x in (7.5, 10.0, 18.0, 25.0, 40.0, 80.0, 300.0):
        assert idm.equilibrium_speed(x, *p) == pytest.approx(float(_ve(x)), rel=1e-13), x
    assert idm.H_MIN == 5.0  # the car length: the gap h - l vanishes
    assert idm.MODEL["parameters"] == {"a": 0.73, "b": 1.67, "v0": 33.3, "T": 1.6, "s0": 2.0, "l": 5.0}


@pytest.mark.parametrize("a", [0.4, 0.73, 1.2, 1.5])
def test_idm_string_unstable_is_wilson_ward(idm, a):
    p = tuple({**idm.PARAMETERS, "a": a}.values())
    decided = 0
    for x in [7.5 + 1.5 * k for k in range(40)]:
        margin = _ww_margin(x, a)
        if abs(margin) < 1e-9:  # marginal: at the edge of the band to rounding
            continue
        assert bool(idm.string_unstable(x, *p)) == (margin > 0), (a, x, margin)
        decided += 1
    assert decided >= 35
    if a > 1.34:  # above CONTROL_C (1.33087 at the defaults) the uniform flow is stable at every headway
        assert not any(idm.string_unstable(7.5 + 0.5 * k, *p) for k in range(200))


def test_idm_neutral_curve_and_critical_point_from_wilson_ward(idm):
    """a_n(h) is the root of Wilson & Ward's margin in a; (H_C, CONTROL_C) its maximum (golden section in mpmath)."""
    p = tuple(idm.PARAMETERS.values())

    def a_n(x):
        return mpmath.findroot(lambda a: _ww_margin(x, a), mpmath.mpf("1.3"))

    for x in (12.0, 20.0, 30.0):
        assert idm.neutral_curve(x, *p) == pytest.approx(float(a_n(x)), rel=1e-10), x
    lo, hi = mpmath.mpf(20), mpmath.mpf(28)
    g = (mpmath.sqrt(5) - 1) / 2
    with mpmath.workdps(25):
        for _ in range(45):
            m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
            if a_n(m1) > a_n(m2):
                hi = m2
            else:
                lo = m1
        h_c = (lo + hi) / 2
        a_c = a_n(h_c)
    assert idm.H_C == pytest.approx(float(h_c), rel=1e-6)  # a flat maximum: h_c to the square root of precision
    assert idm.CONTROL_C == pytest.approx(float(a_c), rel=1e-12)
    assert idm.V_C == pytest.approx(float(_ve(idm.H_C)), rel=1e-13)
    assert idm.CONTROL == "a" and idm.CRITICAL_KIND == "extremum"


def test_idm_reduction_is_kdv_with_its_reason(idm):
    assert idm.REDUCTION == "KdV"
    assert "not 0" in idm.REDUCTION_REASON and "no mKdV kink" in idm.REDUCTION_REASON
    assert not hasattr(idm, "GAMMA_STAR") and not hasattr(idm, "kink_headway")  # never an mKdV kink where it does not apply
    assert idm.KDV["speed"] == pytest.approx(idm.C0, rel=1e-13)
    assert idm.KDV["quadratic"] == pytest.approx(idm.VE2 / 2, rel=1e-12)


def test_idm_constants_at_other_values(idm):
    """constants(a=...) moves the critical point only through the control: V_e does not depend on a."""
    here, there = idm.constants(), idm.constants(b=2.0)
    assert here["H_C"] == pytest.approx(idm.H_C, rel=1e-9) and here["CONTROL_C"] == pytest.approx(idm.CONTROL_C, rel=1e-12)
    p = tuple({**idm.PARAMETERS, "b": 2.0}.values())
    assert idm.neutral_curve(there["H_C"], *p) == pytest.approx(there["CONTROL_C"], rel=1e-12)
    for dx in (-0.5, 0.5):  # the maximum of the neutral curve at the other b
        assert idm.neutral_curve(there["H_C"] + dx, *p) < there["CONTROL_C"]
    with pytest.raises(ValueError, match="unknown parameter"):
        idm.constants(c=1.0)


@pytest.mark.parametrize(("value", "message"), [
    (-1.0, r"T = -1 must be positive \(the model declares symbols\('T', positive=True\)\)"),  # it gave H_C = 24.05
    (0.0, "T = 0 must be positive"),
    ("abc", "T = 'abc' is not a number"),  # float()'s own error, naming neither the model nor the parameter
    (None, "T = None is not a number"),
    (True, "T = True is not a number"),
    (__import__("numpy").True_, "T = (np\\.)?True_? is not a number"),  # float(np.True_) is 1.0
    (float("nan"), "T = nan must be a finite number"),
])
def test_constants_refuse_a_value_that_is_no_number_of_its_sign(idm, value, message):
    with pytest.raises(ValueError, match=f"^{idm.MODEL['name']}: parameter {message}"):
        idm.constants(T=value)


def test_idm_platoon_stability_from_the_single_car_eigenvalues(idm):
    """One car behind a leader at constant speed: lambda^2 - (F_v - F_dv) lambda + F_h = 0 with mpmath's slopes."""
    for a in (0.73, 1.5):
        p = tuple({**idm.PARAMETERS, "a": a}.values())
        for x in (8.0, 15.0, 25.0, 60.0):
            f_h, f_dv, f_v = _slopes(x, a)
            roots = mpmath.polyroots([1, -(f_v - f_dv), f_h])
            assert bool(idm.platoon_stable(x, *p)) == all(mpmath.re(r) < 0 for r in roots), (a, x)
            assert idm.linear_coefficients(x, *p) == pytest.approx((float(f_h), float(f_dv), float(f_v), 0.0), rel=1e-10)


# ---------------------------------------------------------------------------------------------
# the other shipped U, V models through the general path

_AS_LAW = '''
from sympy import symbols as _symbols
v, h_back = _symbols("v h_back", real=True)
a = _symbols("a", positive=True)
F = a * (U * V.subs(h, h_back) - v)
parameters = {**globals().get("parameters", {}), a: 1}
control = a
name = "%s_law"
'''


def _as_law(tmp_path, name: str):
    """models/NAME.py with F = a (U(h) V(h_back) - v) appended (its U and V stay: the law's own names)."""
    path = tmp_path / f"{name}_law.py"
    path.write_text((ROOT / "models" / f"{name}.py").read_text() + _AS_LAW % name)
    return load_model(path)


@pytest.mark.parametrize("name", first_in_default(["gov_family", "ov_bando", "gov_f0_half", "gov_exp_back"]))
def test_shipped_uv_models_as_laws_give_their_generated_constants(tmp_path, name):
    der = derive_law(_as_law(tmp_path, name))
    exact = load_generated(name).CONSTANTS_30
    law = {"H_C": der.critical.h, "A_C": der.critical.p, "C0": der.constants["C0"], **der.reduction.constants}
    assert der.reduction_kind == "mKdV" and set(exact) <= set(law)
    bad = {n: float(_rel(law[n], exact[n])) for n in exact if not _rel(law[n], exact[n]) <= 1e-12}
    assert not bad, bad


def test_gov_exp_back_as_a_law_dips_and_is_accepted(tmp_path):
    """V_e = U V = (tanh(h - 2) + tanh 2)(1 + e^-h / 2) falls by 0.1 % beyond h ~ 5.4, where e^-h/2
    outweighs U': the traffic family accepts the model (U increasing, V decreasing); the law family refused it, so a
    shipped model did not come out the same through the general path. Now a dip within FALL_RTOL = 1 % of the speed it falls from
    is accepted and reported (the test above: every constant of generated/gov_exp_back.py to 1e-12); a law that
    falls further is refused (tests/derive/law/test_bad_laws.py, test_user_corpus_as_laws.py)."""
    der = derive_law(_as_law(tmp_path, "gov_exp_back"))
    assert der.equilibrium.fall.startswith("V_e dips: V_e'(h) = -(F_h + F_hb)/F_v = ")
    drop = float(mpmath.mpf(re.search(r"it falls by ([0-9.e-]+) ", der.equilibrium.fall).group(1)))
    speed = lambda y: (mpmath.tanh(y - 2) + mpmath.tanh(2)) * (1 + mpmath.exp(-y) / 2)  # noqa: E731
    top = mpmath.findroot(lambda y: mpmath.diff(speed, y), 5.4)  # V_e's maximum, then it falls to 1 + tanh 2
    assert drop == pytest.approx(float(speed(top) - (1 + mpmath.tanh(2))), rel=2e-2)  # to the grid's resolution


def test_idm_growth_rate_is_the_exact_ring_root_for_every_wavenumber(idm):
    """max Re lambda of x_n = X exp(lambda t + i theta n) linearised: lambda^2 - lambda [F_v + F_dv (e^{i theta} - 1)]
    - F_h (e^{i theta} - 1) = 0, with mpmath's slopes and polyroots; small theta: its sign is string_unstable's."""
    p = tuple(idm.PARAMETERS.values())
    for x in (12.0, 25.0, 60.0):
        f_h, f_dv, f_v = _slopes(x, idm.PARAMETERS["a"])
        for theta in (1e-3, 0.1, 0.5, 1.5, 3.0):
            z = mpmath.expj(theta) - 1
            roots = mpmath.polyroots([1, -(f_v + f_dv * z), -f_h * z])
            expected = max(mpmath.re(r) for r in roots)
            assert idm.growth_rate(theta, x, *p) == pytest.approx(float(expected), rel=1e-9, abs=1e-15), (x, theta)
        assert (idm.growth_rate(1e-3, x, *p) > 0) == bool(idm.string_unstable(x, *p))


BACKWARD_OV = '''from sympy import symbols, tanh
h, dv, v, h_back = symbols("h dv v h_back", real=True)
a, g, V1, V2, C1, C2, lc = symbols("a g V1 V2 C1 C2 lc", positive=True)
def V(x):
    return V1 + V2 * tanh(C1 * (x - lc) - C2)
F = a * (V(h) - g * V(h_back) - v)
parameters = {a: 2.0, g: 0.2, V1: 6.75, V2: 7.91, C1: 0.13, C2: 1.57, lc: 5}
control = a
'''


def test_constants_lose_the_critical_point_where_the_uniform_flow_stops(tmp_path):
    """A backward-looking OV law, F = a (V(h) - g V(h_back) - v): V_e = (1 - g) V, and the long-wave analysis gives
    a_n = 2 V' (1 - g)^2 / (1 + g) at V's inflection h = lc + C2/C1. At g = 1.5, V_e = -V/2 < 0 there (no forward
    flow; derive refuses a falling V_e): constants() gave a_c = 0.20566 with V_C nan; now every critical constant is
    nan, as is a bound module's, whose texts say so (they quoted the default's mKdV)."""
    from runtime import bind
    from tests.support.laws import derived

    mod = derived(tmp_path, "backward_ov", BACKWARD_OV)
    p = mod.PARAMETERS
    slope = p["V2"] * p["C1"]
    for g in (0.05, 0.5, 0.9):
        c = mod.constants(g=g)
        assert c["H_C"] == pytest.approx(p["lc"] + p["C2"] / p["C1"], rel=1e-12)
        assert c["CONTROL_C"] == pytest.approx(2 * slope * (1 - g) ** 2 / (1 + g), rel=1e-12)
        assert c["V_C"] == pytest.approx((1 - g) * p["V1"], rel=1e-12)
    lost = mod.constants(g=1.5)
    assert all(math.isnan(lost[k]) for k in ("H_C", "CONTROL_C", "V_C"))
    bound = bind(mod, {"g": 1.5})
    assert bound.CRITICAL_KIND == bound.REDUCTION == "none" and "no critical point at g = 1.5" in bound.CRITICAL_REASON
    assert mod.REDUCTION == "mKdV" and bind(mod, {"g": 0.5}).REDUCTION == "mKdV"
