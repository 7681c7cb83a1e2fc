"""The weakly nonlinear equation of any law (derive.law.reduction, derive.law.kdv): mKdV only where the KdV's
quadratic coefficient vanishes, and then the paper's whole kink chain; KdV elsewhere.

References: the shipped U, V models' generated modules (derived through the traffic family's own chain,
derive/traffic), closed forms of the FVDM with Helbing-Tilch's V (its inflection and Wilson & Ward's neutral
curve kappa_n = 2 (V' - lambda)), and every refusal.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import mpmath
import pytest
import sympy as sp

from derive.law import kdv, kink
from derive.law.reduction import GUARD, _mkdv, _point, kdv_coefficients, reduce_law
from derive.law.variables import h, h_back, v
from tests.support.reduction_laws import (
    FVDM,
    FVDM_H_C,
    FVDM_KAPPA_C,
    FVDM_PARAMS,
    HT_V,
    IDM,
    IDM_PARAMS,
    UV_MODELS,
    a,
    idm_critical,
    kappa,
    lam,
    uv_law,
)
from tests.tiers import first_in_default

KINK_NAMES = ("GAMMA_STAR", "THETA_PLUS", "BETA", "AMPLITUDE", "RELAX_C")


def close(x, y, tol=1e-12) -> bool:
    """|x - y| <= tol max(|y|, 1) (zeros compared absolutely)."""
    return abs(mpmath.mpf(x) - mpmath.mpf(y)) <= tol * max(abs(mpmath.mpf(y)), 1)


@cache
def uv_reduction(name: str):
    """(reduction, a_c found by the law's neutral curve, generated module) of a U, V model at its module's H_C."""
    F, params, mod = uv_law(name)
    h_c = mpmath.mpf(mod.CONSTANTS_30["H_C"])
    a_c = kdv.neutral_value(F, {a: 1, **params}, h_c, control=a)
    at = {a: a_c, **params}
    v_c = kdv.equilibrium_speed(F, at, h_c, control=a)
    return reduce_law(F, at, h_c, v_c, control=a), a_c, mod


@pytest.mark.parametrize("name", first_in_default(UV_MODELS))
def test_uv_law_gives_the_traffic_modules_constants(name):
    """F = a (U(h) V(h_back) - v): CONTROL_C == A_C and every constant, C_mn and dispersion coefficient of
    generated/NAME.py to 1e-12, through the general path (the law's expansion and the general solvability)."""
    red, a_c, mod = uv_reduction(name)
    assert close(a_c, mod.CONSTANTS_30["A_C"])
    assert red.kind == "mKdV"
    assert "vanishes" in red.reason and "gamma*" in red.reason
    assert red.kdv is None
    names = [n for n in mod.CONSTANTS_30 if n not in ("H_C", "A_C")]
    assert len(names) >= 25
    bad = {n: (red.constants[n], mod.CONSTANTS_30[n]) for n in names if not close(red.constants[n], mod.CONSTANTS_30[n])}
    assert not bad
    assert set(red.c_mn) == set(mod.C_MN_30)
    assert all(close(red.c_mn[k], mod.C_MN_30[k]) for k in mod.C_MN_30)
    assert len(red.dispersion) == len(mod.DISPERSION)
    assert all(abs(complex(x) - y) <= 1e-12 * max(abs(y), 1) for x, y in zip(red.dispersion, mod.DISPERSION, strict=True))
    # what the U, V form never produces, and its kink scale sqrt 6
    assert close(red.constants["K"], mpmath.sqrt(6))
    assert all(red.constants[n] == 0 for n in ("X_DR", "X_RR", "X_RR_GAMMA", "C0_SHIFT"))


def test_quadratic_zero_of_the_paper_model_is_its_critical_point():
    """On the neutral curve of the paper's law, V_e''/2 vanishes once in [1.2, 2.2]: at H_C, with a = A_C."""
    F, params, mod = uv_law("gov_paper")
    zeros = kdv.quadratic_zeros(F, {a: 1, **params}, 1.2, 2.2, control=a, samples=6)
    assert len(zeros) == 1
    assert close(zeros[0]["h"], mod.CONSTANTS_30["H_C"])
    assert close(zeros[0]["control"], mod.CONSTANTS_30["A_C"])


def test_paper_model_off_its_inflection_is_kdv():
    """On the neutral curve away from (UV)'' = 0 the same law reduces to KdV: no kink constant at all."""
    F, params, _ = uv_law("gov_paper")
    h0 = mpmath.mpf(5) / 2
    _, v_n, at = kdv.neutral_point(F, {a: 1, **params}, h0, control=a)
    red = reduce_law(F, at, h0, v_n, control=a)
    assert red.kind == "KdV"
    assert red.constants == {}
    assert "no mKdV kink applies" in red.reason
    assert red.kdv["quadratic"] != 0


def test_idm_reduces_to_kdv_at_its_critical_point():
    """The IDM's V_e has no inflection on its neutral curve: KdV at the curve's maximum, with the soliton laws."""
    h_c, a_c, v_c, at = idm_critical()
    assert 20 < h_c < 30 and 1 < a_c < 2  # the maximum of a_n(h) (scanned in test_reduction_kdv)
    red = reduce_law(IDM, at, h_c, v_c, control=a)
    assert red.kind == "KdV"
    assert "not an inflection point" in red.reason and "no mKdV kink applies" in red.reason
    assert not any(n in red.constants for n in KINK_NAMES)
    for key in ("quadratic", "dispersive", "speed", "amplitude", "width", "speed_shift", "control_side"):
        assert key in red.kdv
    assert red.kdv["quadratic"] < 0 and red.kdv["dispersive"] > 0 and red.kdv["width"] > 0
    assert kdv.quadratic_zeros(IDM, IDM_PARAMS, 8, 80, control=a, samples=12) == []


def test_fvdm_inflection_is_its_critical_point_and_mkdv():
    """FVDM (x'' = kappa (V(h) - v) + lambda dv): V_e''/2 vanishes on the curve only at the inflection of V, where
    kappa_n = 2 (V' - lambda); there the mKdV with a kink; at h = 20 the KdV."""
    zeros = kdv.quadratic_zeros(FVDM, FVDM_PARAMS, 8, 40, control=kappa, samples=16)
    assert len(zeros) == 1
    assert close(zeros[0]["h"], sp.N(FVDM_H_C, 40))
    assert close(zeros[0]["control"], sp.N(FVDM_KAPPA_C, 40))
    h_c = mpmath.mpf(sp.N(FVDM_H_C, 50))
    _, v_c, at = kdv.neutral_point(FVDM, FVDM_PARAMS, h_c, control=kappa)
    red = reduce_law(FVDM, at, h_c, v_c, control=kappa)
    assert red.kind == "mKdV"
    assert red.kdv is None
    assert red.constants["GAMMA_STAR"] > 0 and red.constants["AMPLITUDE"] > 0
    # the symmetric kinks of a law without h_back (beta = 0), and the term the U, V form never has
    assert red.constants["BETA"] == 0
    assert close(red.constants["THETA_PLUS"], 1 / mpmath.sqrt(2))
    assert red.constants["X_DR"] != 0
    _, v_n, at20 = kdv.neutral_point(FVDM, FVDM_PARAMS, 20, control=kappa)
    red20 = reduce_law(FVDM, at20, 20, v_n, control=kappa)
    assert red20.kind == "KdV" and red20.constants == {}


def test_kdv_along_the_fvdm_neutral_curve():
    """kdv_along: the control is kappa_n = 2 (V' - lambda), the speed V' and the quadratic coefficient V''/2
    (closed forms); a headway where the flow is stable for every kappa has no point."""
    vals = {s: sp.N(x, 50) for s, x in FVDM_PARAMS.items()}
    rows = kdv.kdv_along(FVDM, FVDM_PARAMS, [12, 20, 40], control=kappa)
    for row in rows[:2]:
        Vp = mpmath.mpf(sp.N(sp.diff(HT_V, h).subs({h: row["h"], **vals}), 40))
        Vpp = mpmath.mpf(sp.N(sp.diff(HT_V, h, 2).subs({h: row["h"], **vals}), 40))
        assert close(row["control"], 2 * (Vp - mpmath.mpf(vals[lam])))
        assert close(row["speed"], Vp)
        assert close(row["quadratic"], Vpp / 2)
    assert rows[2]["control"] is None and "quadratic" not in rows[2]


# ---------------------------------------------------------------------------------------------- refusals


def _paper():
    F, params, mod = uv_law("gov_paper")
    h_c, a_c = mpmath.mpf(mod.CONSTANTS_30["H_C"]), mpmath.mpf(mod.CONSTANTS_30["A_C"])
    return F, {a: a_c, **params}, h_c, kdv.equilibrium_speed(F, {a: a_c, **params}, h_c, control=a)


def test_refuses_bad_arguments():
    F, params, h_c, v_c = _paper()
    with pytest.raises(ValueError, match="reduce_law: F must be a sympy expression"):
        reduce_law("a*(h - v)", params, h_c, v_c)
    with pytest.raises(ValueError, match=r"reduce_law: F has symbols \['q'\]"):
        reduce_law(F + sp.Symbol("q"), params, h_c, v_c)
    with pytest.raises(ValueError, match="kdv_coefficients: params is empty"):
        kdv_coefficients(v - h, {}, 1, 1)
    with pytest.raises(ValueError, match="reduce_law: control kappa is not in params"):
        reduce_law(F, params, h_c, v_c, control=kappa)


def test_refuses_points_off_the_uniform_flow_or_the_neutral_curve():
    F, params, h_c, v_c = _paper()
    with pytest.raises(ValueError, match="expected the uniform flow v = V_e"):
        reduce_law(F, params, h_c, v_c + 1e-3, control=a)
    with pytest.raises(ValueError, match="expected a point on the neutral curve"):
        reduce_law(F, {a: 2 * params[a]}, h_c, v_c, control=a)
    with pytest.raises(ValueError, match=r"dF/dv = .* expected < 0"):
        reduce_law(a * (v - sp.tanh(h)), {a: 1}, 1, mpmath.tanh(1), control=a)


def test_refuses_an_mkdv_without_kinks():
    """U = h + (h - 2)^3: the inflection h = 2 lies on the neutral curve a_n = 2 U' = 2, but V_e''' = 6 > 0, so
    the mKdV has no kink on the unstable side."""
    with pytest.raises(ValueError, match=r"V_e''' = 6.* is not < 0 at h_c"):
        reduce_law(a * (h + (h - 2) ** 3 - v), {a: 2}, 2, 2, control=a)


def test_refuses_a_negative_dispersion():
    """g2 <= 0 has no real kink scale (a doctored point: no shipped law comes near it)."""
    F, params, h_c, v_c = _paper()
    with mpmath.workdps(30 + GUARD):
        pt = _point(F, params, h_c, v_c, a, "reduce_law")
        bad = dataclasses.replace(pt, coeff={**pt.coeff, "g2": -pt.coeff["g2"]})
        with pytest.raises(ValueError, match=r"dispersive coefficient g2 = .* is not > 0"):
            _mkdv(bad, 1)


def test_kink_solvability_refusals():
    with pytest.raises(ValueError, match="singular: no unique gamma"):
        kink.solve(mpmath.mpf(1) / 2, {}, {kink.R1: 1})
    with pytest.raises(ValueError, match="no R'/gamma term"):
        kink.paper_form({kink.R1: 1}, {}, mpmath.mpf(1) / 2)


def test_equilibrium_and_neutral_curve_refusals(monkeypatch):
    with pytest.raises(ValueError, match=r"equilibrium_speed: F\(h, 0, 0, h\) = .* <= 0 at h = 5"):
        kdv.equilibrium_speed(FVDM, FVDM_PARAMS, 5, control=kappa)
    with pytest.raises(ValueError, match="expected a bounded equilibrium speed"):
        kdv.equilibrium_speed(a * (1 + sp.exp(-v)) + 0 * h, {a: 1}, 3, control=a)
    with pytest.raises(ValueError, match=r"neutral_value: the control a's default -1(\.0)? is not > 0"):
        kdv.neutral_value(IDM, {**IDM_PARAMS, a: -1}, 20, control=a)
    with pytest.raises(ValueError, match="neutral_point: control kappa is not in params"):
        kdv.neutral_point(IDM, IDM_PARAMS, 20, control=kappa)
    with pytest.raises(ValueError, match="quadratic: params is empty"):
        kdv.quadratic(IDM, {}, 20)
    with pytest.raises(ValueError, match="quadratic_zeros: h_lo = 3 is not below h_hi = 2"):
        kdv.quadratic_zeros(FVDM, FVDM_PARAMS, 3, 2, control=kappa)
    # a curve that has values at the scan points but not between them (a doctored quadratic)
    real = kdv.quadratic
    grid = {mpmath.mpf(x) for x in (14, 20)}

    def patched(F, params, x, **kw):
        return real(F, params, x, **kw) if mpmath.mpf(x) in grid else None

    monkeypatch.setattr(kdv, "quadratic", patched)
    with pytest.raises(ValueError, match="the neutral curve ends inside the bracket"):
        kdv.quadratic_zeros(FVDM, FVDM_PARAMS, 14, 20, control=kappa, samples=2)


def test_no_neutral_point_where_the_law_is_stable_for_every_control():
    """The FVDM at h = 40 (V' = V2 C1 sech^2 < lambda): stable for every kappa, so no neutral value."""
    assert kdv.neutral_value(FVDM, FVDM_PARAMS, 40, control=kappa) is None
    assert kdv.neutral_point(FVDM, FVDM_PARAMS, 40, control=kappa) is None
    assert kdv.quadratic(FVDM, FVDM_PARAMS, 40, control=kappa) is None
    assert h_back not in FVDM.free_symbols
