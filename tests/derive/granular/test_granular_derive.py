"""The granular family (section 4): constants against the paper, generated code against sympy, eq. (4)."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.model import H
from tests.conftest import GRANULAR_MODELS, load_generated
from tests.derive.traffic.test_paper_constants import assert_printed
from tests.tiers import first_in_default


def test_paper_critical_point(granular_derivations):
    der = granular_derivations["granular_paper"]
    assert der.closed_forms["H_C"] == 2  # the text: h_c = 2, exactly
    assert_printed(der.constants["T_C"], "3.95798")  # the text before Fig. 3


def test_paper_scaled_variables_where_the_paper_is_right(granular_derivations):
    """For c0 = 1, zeta = 2 the printed eps = 3 sqrt(c0) sqrt(-mu)/zeta and z = (2 zeta/(3 c0)) eps (x + c0 t) hold."""
    c = granular_derivations["granular_paper"].constants
    assert float(c["C0"]) == 1.0
    assert abs(float(c["EPS_COEFF"]) - 3 * 1 / 2) < 1e-15
    assert abs(float(c["Z_COEFF"]) - (2 * 2 / 3) * 1.5) < 1e-15


def test_printed_time_scale_does_not_hold(granular_derivations):
    """tau = eps^3 beta t (printed) is 27/zeta^3 times the derived time scale; the derived one is checked
    against the exact dispersion relation in VERIFICATION and below."""
    c = granular_derivations["granular_paper"].constants
    printed = float(c["EPS_COEFF"]) ** 3 * 4 / (3 * math.sqrt(float(c["C0"])))
    assert abs(printed / float(c["TAU_COEFF"]) - 27 / 8) < 1e-12


def test_second_model_closed_forms(granular_derivations):
    der = granular_derivations["granular_atan_exp"]
    assert der.closed_forms["H_C"] == sp.Rational(3, 2)
    assert sp.simplify(der.closed_forms["T_C"] - 4 * sp.exp(sp.Rational(3, 2))) == 0
    assert abs(float(der.constants["EPS_COEFF"]) - 3 * 2 / 1.5) < 1e-14  # eps = 3 c0 sqrt(-mu)/zeta, c0 = 2
    # the printed eps = 3 sqrt(c0) sqrt(-mu)/zeta would be sqrt(2) smaller
    assert abs(3 * math.sqrt(2) / 1.5 / float(der.constants["EPS_COEFF"]) - 1 / math.sqrt(2)) < 1e-14


@pytest.mark.parametrize("name", first_in_default(GRANULAR_MODELS))
def test_constants_match_the_derivation(granular_derivations, name):
    mod = load_generated(name)
    der = granular_derivations[name]
    for key, value in der.constants.items():
        assert getattr(mod, key) == float(value), key
        assert abs(mpmath.mpf(mod.CONSTANTS_30[key]) - value) <= mpmath.mpf(10) ** -28 * max(1, abs(value)), key
    assert mod.MODEL["family"] == "granular"
    assert mod.MODEL["is_paper_model"] == (name == "granular_paper")
    assert all(rec["residual"] <= rec["tolerance"] for rec in mod.VERIFICATION.values())


def _sympy_dv(der, h, v, noise, zeta, T):
    """dv of eq. (1d_powder) from the model's sympy expressions, in mpmath."""
    u = sp.lambdify(H, der.U, "mpmath")
    dphi = sp.lambdify(H, sp.diff(der.phi, H), "mpmath")
    n = len(h)
    out = []
    for i in range(n):
        a, b = (i + 1) % n, (i - 1) % n
        drag = zeta * (u((h[i] + h[a]) / 2) - u((h[b] + h[i]) / 2) - v[i])
        out.append(drag + T * (dphi(h[a]) + dphi(h[b]) - 2 * dphi(h[i])) + noise[i])
    return out


@pytest.mark.parametrize("name", first_in_default(GRANULAR_MODELS))
def test_numba_rhs_matches_the_symbolic_expression(granular_derivations, name):
    mod = load_generated(name)
    der = granular_derivations[name]
    zeta, T = float(der.constants["ZETA"]), 0.9 * float(der.constants["T_C"])
    rng = np.random.default_rng(4)
    for n in (3, 8, 65):
        h = float(der.constants["H_C"]) + rng.uniform(-0.4, 0.4, n)
        v = rng.uniform(-0.2, 0.2, n)
        noise = rng.uniform(-0.01, 0.01, n)
        dh, dv = np.empty(n), np.empty(n)
        drive = mod.rhs(h, v, noise, dh, dv, zeta, T)
        expected = _sympy_dv(der, [mpmath.mpf(x) for x in h], v, noise, zeta, T)
        scale = max(1.0, max(abs(float(e)) for e in expected))
        assert np.max(np.abs(dv - np.array([float(e) for e in expected]))) <= 1e-12 * scale
        assert np.array_equal(dh, v)
        u = sp.lambdify(H, der.U, "mpmath")
        mean_u = sum(u((mpmath.mpf(h[i]) + h[(i + 1) % n]) / 2) for i in range(n)) / n
        assert abs(drive - float(mean_u)) <= 1e-13
        ref_dh, ref_dv = np.empty(n), np.empty(n)
        assert abs(mod.rhs_reference(h, v, noise, ref_dh, ref_dv, zeta, T) - drive) <= 1e-13
        assert np.max(np.abs(ref_dv - dv)) <= 1e-12 * scale


@pytest.mark.parametrize("name", first_in_default(GRANULAR_MODELS))
def test_generated_linear_kernels(granular_derivations, name):
    """neutral_curve, growth_rate and scaled_variables of the module against sympy and eq. (4)."""
    mod = load_generated(name)
    der = granular_derivations[name]
    u1 = sp.lambdify(H, sp.diff(der.U, H), "mpmath")
    p2 = sp.lambdify(H, sp.diff(der.phi, H, 2), "mpmath")
    for x in (float(der.constants["H_C"]) - 0.1, float(der.constants["H_C"]) + 0.05):
        assert abs(mod.neutral_curve(x) / float(u1(x) ** 2 / p2(x)) - 1) < 1e-13
    # at T = T_c (1 + nu) the scaled growth rate is -i k^3 - eps k^2 (1 + k^2) up to O(nu)
    nu = 1e-6
    sv = mod.scaled_variables(-nu)
    for k in (0.5, 1.0, 2.0):
        theta = sv["z_scale"] * k
        lam = (mod.growth_rate(theta, mod.T_C * (1 + nu), mod.H_C) - 1j * mod.C0 * theta) / sv["tau_scale"]
        assert abs(lam.imag + k**3) < 1e-3 * k**3
        assert abs(lam.real + sv["eps"] * k**2 * (1 + k**2)) < 1e-3 * sv["eps"] * k**2 * (1 + k**2)
    with pytest.raises(ValueError, match="mu < 0"):
        mod.scaled_variables(0.01)


def _worst_shared_errors(mod, lo, hi, n=2000):
    """Largest absolute errors of bond_from(site_tanh(a), site_tanh(b)) against U~((a + b)/2) and of
    force_from(site_tanh(a)) against phi'(a), both in mpmath, for a, b in [lo, hi]."""
    rng = np.random.default_rng(7)
    a = rng.uniform(lo, hi, n)
    b = np.clip(a + rng.uniform(-2, 2, n), lo, hi)
    bond_err = force_err = 0.0
    for x, z in zip(a, b, strict=True):
        s, s_next = mod.site_tanh(x), mod.site_tanh(z)
        exact_u = mpmath.tanh((mpmath.mpf(x) + z) / 2 - 2) + mpmath.tanh(2)
        exact_f = -2 * mpmath.tanh(x) * mpmath.sech(x) ** 2
        bond_err = max(bond_err, float(abs(mod.bond_from(s, s_next) - exact_u)))
        force_err = max(force_err, float(abs(mod.force_from(s) - exact_f)))
    return bond_err, force_err


def test_shared_tanh_kernels_of_the_paper_model():
    """U~ = tanh(m - 2) + tanh 2 and phi' = -2 tanh sech^2 through one tanh per site, s = tanh(y/2 - 1).
    The identities are exact; in double the bond is as good as the direct form, and phi' loses a little
    only near y = 0 (tanh y from tanh(2X + 2) cancels there, 1 - tanh^2 2 = 0.07 in the denominator)."""
    mod = load_generated("granular_paper")
    assert mod.SHARED_TANH
    bond_err, force_err = _worst_shared_errors(mod, 1.0, 12.0)  # measured 5.1e-16, 8.0e-16
    assert bond_err <= 1e-15 and force_err <= 1.2e-15
    bond_err, force_err = _worst_shared_errors(mod, -3.0, 12.0)  # through y = 0 (a collision): 4.5e-16, 5.0e-15
    assert bond_err <= 1e-15 and force_err <= 1e-14
    # the same values as the direct kernels, and at h_c exactly U~ = tanh 2
    y = np.linspace(1.0, 8.0, 101)
    assert max(abs(mod.bond_from(mod.site_tanh(a), mod.site_tanh(b)) - mod.bond(0.5 * (a + b)))
               for a, b in zip(y, y[::-1], strict=True)) <= 1e-15
    assert max(abs(mod.force_from(mod.site_tanh(a)) - mod.force(a)) for a in y) <= 1.5e-15
    assert mod.bond_from(mod.site_tanh(2.0), mod.site_tanh(2.0)) == mod.bond(2.0) == math.tanh(2.0)


def test_models_without_shared_tanh_keep_the_direct_kernels():
    mod = load_generated("granular_atan_exp")
    assert mod.SHARED_TANH is False
    assert not hasattr(mod, "site_tanh") and not hasattr(mod, "bond_from")


def test_shared_tanh_forms_detection_and_identities():
    """shared_tanh_forms on other models: multiples of a common half-slope are shared (and the forms are the
    direct ones, in mpmath); anything else is refused, so those models keep the direct path."""
    from derive.granular.shared_tanh import shared_tanh_forms

    y, s, s_next = sp.symbols("y s s_next")
    U, phi = sp.tanh(2 * y - 3) + sp.tanh(3), sp.sech(y / 3) ** 2  # bond slope 2 = 3 * (1/3 * 2)
    forms = shared_tanh_forms(U, sp.diff(phi, y), y)
    assert forms["slope"] == sp.Rational(1, 3) and forms["offset"] == sp.Rational(-1, 2)
    site = sp.lambdify(y, sp.tanh(forms["slope"] * y + forms["offset"]), "mpmath")
    bond_from = sp.lambdify((s, s_next), forms["bond"], "mpmath")
    force_from = sp.lambdify(s, forms["force"], "mpmath")
    u, dphi = sp.lambdify(y, U, "mpmath"), sp.lambdify(y, sp.diff(phi, y), "mpmath")
    for a, b in ((0.2, 1.9), (1.5, 1.5), (3.0, 0.7)):
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        assert abs(bond_from(site(a), site(b)) - u((a + b) / 2)) < mpmath.mpf(10) ** -35
        assert abs(force_from(site(a)) - dphi(a)) < mpmath.mpf(10) ** -35
    tanh_phi = sp.diff(sp.sech(y) ** 2, y)
    assert shared_tanh_forms(sp.tanh(y - 2), sp.diff(sp.exp(-y), y), y) is None  # phi' has no tanh
    assert shared_tanh_forms(sp.atan(y), tanh_phi, y) is None  # U~ is not a tanh
    assert shared_tanh_forms(sp.tanh(sp.sqrt(2) * y), tanh_phi, y) is None  # no common rational slope
    assert shared_tanh_forms(sp.tanh(y**2), tanh_phi, y) is None  # not affine
    assert shared_tanh_forms(sp.tanh(y - 2) + y, tanh_phi, y) is None  # another function of y
    assert shared_tanh_forms(sp.tanh(20 * y), tanh_phi, y) is None  # multiple too large


@pytest.mark.parametrize("name", first_in_default(GRANULAR_MODELS))
def test_every_emitted_constant_is_backed_by_a_check(granular_verifications, name):
    from derive.core.checks import backing
    from derive.granular.derivation import GRANULAR_CONSTANTS

    backed = backing(granular_verifications[name], (*GRANULAR_CONSTANTS, "DISPERSION"))
    assert not [constant for constant, checks in backed.items() if not checks]


def test_granular_identities_are_enforced(granular_verifications):
    """The eq. (4) residuals and the neutral-curve identity are checks of the record, all exactly 0."""
    identities = [k for k in granular_verifications["granular_paper"] if k.startswith("identity:")]
    assert any("eq. (4)" in k for k in identities) and any("neutral curve" in k for k in identities)


def test_a_broken_granular_identity_refuses_the_model(granular_derivations, monkeypatch):
    """A wrong scale of eq. (4) (b off by 10 %) leaves its identities non-zero: verification fails."""
    import dataclasses

    from derive.core import linear
    from derive.errors import VerificationError
    from derive.granular import verify

    der = granular_derivations["granular_paper"]
    near = der.generic.near_neutral
    wrong = {**der.generic.scaling, "b": der.generic.scaling["b"] * sp.Rational(11, 10)}
    checks = {f"eq. (4): {k}": v for k, v in linear.reduced_equation_residuals(near, wrong).items()}
    broken = dataclasses.replace(der, generic=dataclasses.replace(der.generic, checks={**der.generic.checks, **checks}))
    with pytest.raises(VerificationError, match=r"identity: eq\. \(4\)"):
        verify(broken)
