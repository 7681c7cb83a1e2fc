"""The KdV coefficients and soliton laws of a law, and verify_reduction's independent checks.

References computed here, not by the code under test: the paper's eq. (dispersion) on the neutral curve of the
OV law F = a (V(h) - v) (a_n = 2 V', c0 = V', -i theta^3 c0/6, -c0^2 (a - a_n)/a_n^2 theta^2); Wilson & Ward's
criterion F_h = F_v^2/2 - F_dv F_v (laws without h_back) with F's slopes by mpmath.diff; the ring's slow root by
the quadratic formula and mpmath.taylor. verify_reduction (the exact lattice residual, quadratures) must pass on
the right reductions and fail on doctored ones.
"""

from __future__ import annotations

import dataclasses

import mpmath
import pytest
import sympy as sp

from derive.law import kdv
from derive.law.reduction import kdv_coefficients, reduce_law, verify_reduction
from derive.law.variables import dv, h, h_back, v
from tests.support.reduction_laws import FVDM, FVDM_H_C, FVDM_PARAMS, IDM, IDM_PARAMS, a, idm_critical, kappa, uv_law
from tests.tiers import first_in_default


def close(x, y, tol=1e-12) -> bool:
    return abs(mpmath.mpf(x) - mpmath.mpf(y)) <= tol * max(abs(mpmath.mpf(y)), 1)


def failed(record: dict) -> list[str]:
    return [k for k, r in record.items() if not r["residual"] <= r["tolerance"]]


OV = a * (sp.tanh(h - 2) + sp.tanh(2) - v)


@pytest.mark.parametrize("h0", ["2.5", "1.3"])
def test_ov_kdv_coefficients_are_the_papers_dispersion(h0):
    """F = a (V(h) - v) off the inflection: a_n = 2 V', speed V', dispersive V'/6, diffusion -V'/2 (eq. dispersion
    with a = a_n (1 - eps^2)), quadratic V''/2; the soliton's width is sqrt(3/7) for every V (the selection's
    numbers 7 alpha1 - 20 g3 b^2 = 0 with alpha1 = -V'/2 (1 + dc/V'), g3 = -V'/24)."""
    h0 = mpmath.mpf(h0)
    Vp = 1 - mpmath.tanh(h0 - 2) ** 2
    Vpp = -2 * mpmath.tanh(h0 - 2) * Vp
    a_n, v_n, at = kdv.neutral_point(OV, {a: 1}, h0, control=a)
    assert close(a_n, 2 * Vp)
    k = kdv_coefficients(OV, at, h0, v_n, control=a)
    assert close(k["speed"], Vp)
    assert close(k["dispersive"], Vp / 6)
    assert close(k["diffusion"], -Vp / 2)
    assert close(k["quadratic"], Vpp / 2)
    assert close(k["width"], mpmath.sqrt(mpmath.mpf(3) / 7))
    assert close(k["amplitude"], 6 * (Vp / 6) * (mpmath.mpf(7) / 3) / (Vpp / 2))
    assert k["control_side"] == -1  # the OV soliton lives on the linearly stable side (a > a_n)


def test_idm_neutral_curve_is_wilson_and_ward():
    """At the neutral value of a, F_h = F_v^2/2 - F_dv F_v (slopes by mpmath.diff), and a_n is largest at h_c."""
    h_c, a_c, _, _ = idm_critical()
    for h0 in (15, 25, 40):
        a_n, v_n, at = kdv.neutral_point(IDM, IDM_PARAMS, h0, control=a)
        f = sp.lambdify((h, dv, v), IDM.xreplace(at), "mpmath")
        fh, fdv, fv = (mpmath.diff(f, (h0, 0, v_n), order) for order in ((1, 0, 0), (0, 1, 0), (0, 0, 1)))
        assert abs(fh - (fv**2 / 2 - fdv * fv)) <= 1e-25 * abs(fh)
        assert a_n < a_c
    for dh in (-0.5, 0.5):
        assert kdv.neutral_value(IDM, IDM_PARAMS, h_c + dh, control=a) < a_c


def test_kdv_diffusion_is_the_ring_dispersions():
    """'diffusion': d/d(eps^2) of the theta^2 coefficient of the ring's slow root at control_n (1 - eps^2), by
    mpmath.taylor of the closed-form root and a central difference in eps^2 (IDM at its critical point)."""
    h_c, a_c, v_c, at = idm_critical()
    k = kdv_coefficients(IDM, at, h_c, v_c, control=a)

    def k2(e2):
        law = IDM.xreplace({**at, a: a_c * (1 - e2)})
        f = sp.lambdify((h, dv, v, h_back), law, "mpmath")
        g = [mpmath.diff(f, (h_c, 0, v_c, h_c), tuple(int(j == i) for j in range(4))) for i in range(4)]

        def sigma(theta):
            e = mpmath.exp(1j * theta)
            b = g[1] * (e - 1) + g[2]
            cc = (e - 1) * (g[0] + g[3] / e)
            return (b + mpmath.sqrt(b**2 + 4 * cc)) / 2

        return mpmath.taylor(sigma, 0, 2)[2]

    e2 = mpmath.mpf("1e-12")
    slope = (k2(e2) - k2(-e2)) / (2 * e2)
    # sigma contains eps^2 diffusion (i theta)^2
    assert close(-slope.real, k["diffusion"], 1e-9)


@pytest.fixture(scope="module")
def cases():
    """{name: (F, params at the point, h, v, control, reduction)}: mKdV and KdV points of the test laws."""
    out = {}
    F, params, mod = uv_law("gov_paper")
    h_c, a_c = mpmath.mpf(mod.CONSTANTS_30["H_C"]), mpmath.mpf(mod.CONSTANTS_30["A_C"])
    at = {a: a_c, **params}
    out["gov_paper mKdV"] = (F, at, h_c, kdv.equilibrium_speed(F, at, h_c, control=a), a)
    h_f = mpmath.mpf(sp.N(FVDM_H_C, 50))
    _, v_f, at_f = kdv.neutral_point(FVDM, FVDM_PARAMS, h_f, control=kappa)
    out["FVDM mKdV"] = (FVDM, at_f, h_f, v_f, kappa)
    _, v20, at20 = kdv.neutral_point(FVDM, FVDM_PARAMS, 20, control=kappa)
    out["FVDM KdV"] = (FVDM, at20, mpmath.mpf(20), v20, kappa)
    h_i, _, v_i, at_i = idm_critical()
    out["IDM KdV"] = (IDM, at_i, h_i, v_i, a)
    return {n: (*c, reduce_law(c[0], c[1], c[2], c[3], control=c[4])) for n, c in out.items()}


@pytest.mark.parametrize("name", first_in_default(["gov_paper mKdV", "IDM KdV", "FVDM mKdV", "FVDM KdV"], first=2))
def test_verify_reduction_passes(cases, name):
    """Every independent check holds; the kink's gamma_pm, gamma*, alpha (mKdV) or the soliton's width (KdV) are
    among them (quadratures of the exact lattice residual)."""
    F, at, h0, v0, control, red = cases[name]
    assert red.kind == name.split()[-1]
    record = verify_reduction(F, at, h0, v0, red, control=control)
    assert not failed(record)
    backs = {b for r in record.values() for b in r["backs"]}
    wanted = {"GAMMA_STAR", "ALPHA", "C0", "UV3", "REDUCTION"} if red.kind == "mKdV" else {"KDV", "REDUCTION"}
    assert wanted <= backs
    if red.kind == "KdV":
        assert any(k.startswith("KDV width") for k in record)


def _doctored(red, **changes):
    if red.kind == "mKdV":
        return dataclasses.replace(red, constants={**red.constants, **changes})
    return dataclasses.replace(red, kdv={**red.kdv, **changes})


# one wrong constant of each reduction in the default tier (each a set of quadratures), all of them in the second
@pytest.mark.parametrize(("name", "key", "factor", "check"), [
    ("gov_paper mKdV", "GAMMA_STAR", "1.000001", "GAMMA_STAR: quadrature"),
    pytest.param("gov_paper mKdV", "ALPHA", "1.000001", "ALPHA: quadrature", marks=pytest.mark.full),
    # a wrong scale: the leading order no longer vanishes
    pytest.param("FVDM mKdV", "K", "1.001", "GAMMA_STAR: quadrature", marks=pytest.mark.full),
    ("IDM KdV", "width", "1.000001", "KDV width"),
    pytest.param("FVDM KdV", "dispersive", "1.001", "KDV dispersive", marks=pytest.mark.full),
])
def test_verify_reduction_catches_a_wrong_constant(cases, name, key, factor, check):
    F, at, h0, v0, control, red = cases[name]
    source = red.constants if red.kind == "mKdV" else red.kdv
    bad = _doctored(red, **{key: source[key] * mpmath.mpf(factor)})
    record = verify_reduction(F, at, h0, v0, bad, control=control)
    assert any(k.startswith(check) for k in failed(record))


def test_verify_reduction_catches_a_wrong_kind(cases):
    """A KdV reported at the FVDM's inflection (where V_e'' = 0) fails the REDUCTION check."""
    F, at, h0, v0, control, red = cases["FVDM mKdV"]
    k = kdv_coefficients(F, at, h0, v0, control=control)
    wrong = dataclasses.replace(red, kind="KdV", constants={}, kdv={n: x for n, x in k.items() if n != "width"})
    record = verify_reduction(F, at, h0, v0, wrong, control=control)
    assert "REDUCTION: V_e''(h_c) != 0 (KdV)" in failed(record)
