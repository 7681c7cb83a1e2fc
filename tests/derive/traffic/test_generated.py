"""Generated modules: they import without sympy, match the symbolic expressions, and do not drift."""

from __future__ import annotations

import subprocess
import sys

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.model import H
from tests.conftest import MODELS, ROOT, load_generated
from tests.tiers import first_in_default


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_constants_match_the_derivation(derivations, name):
    mod = load_generated(name)
    der = derivations[name]
    for key, value in der.constants.items():
        assert getattr(mod, key) == float(value), key
        assert abs(mpmath.mpf(mod.CONSTANTS_30[key]) - value) <= mpmath.mpf(10) ** -28 * max(1, abs(value)), key
    assert mod.MODEL["sha256"] == der.model.sha256
    assert set(mod.C_MN) == set(der.c_mn)


def _sympy_rhs(der, r, v, a, h):
    """dv of eq. (rOV2) from the model's sympy expressions, evaluated in mpmath."""
    u = sp.lambdify(H, der.U, "mpmath")
    w = sp.lambdify(H, der.V, "mpmath")
    n = len(r)
    return [a * (u(h + r[(i + 1) % n]) * w(h + r[i]) - u(h + r[i]) * w(h + r[(i - 1) % n]) - v[i]) for i in range(n)]


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_numba_rhs_matches_the_symbolic_expression(derivations, name):
    mod = load_generated(name)
    der = derivations[name]
    rng = np.random.default_rng(20261213)
    for n in (3, 7, 64):
        r = rng.uniform(-0.5, 0.5, n)
        v = rng.uniform(-0.3, 0.3, n)
        a, h = 1.3, float(der.constants["H_C"])
        dr, dv = np.empty(n), np.empty(n)
        mod.rhs(r, v, dr, dv, a, h)
        expected = np.array([float(x) for x in _sympy_rhs(der, r, v, a, h)])
        np.testing.assert_array_equal(dr, v)
        np.testing.assert_allclose(dv, expected, rtol=1e-12, atol=1e-12)
        dr_ref, dv_ref = np.empty(n), np.empty(n)
        mod.rhs_reference(r, v, dr_ref, dv_ref, a, h)
        np.testing.assert_allclose(dv, dv_ref, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_model_functions_and_curves(derivations, name):
    mod = load_generated(name)
    der = derivations[name]
    u = sp.lambdify(H, der.U, "mpmath")
    w = sp.lambdify(H, der.V, "mpmath")
    c0 = sp.lambdify(H, sp.diff(der.U * der.V, H), "mpmath")
    dh = sp.lambdify(H, sp.diff(der.U, H) * der.V - der.U * sp.diff(der.V, H), "mpmath")
    for h in np.linspace(0.8, 3.5, 7):
        assert mod.U(h) == pytest.approx(float(u(h)), rel=1e-14)
        assert mod.V(h) == pytest.approx(float(w(h)), rel=1e-14)
        assert mod.site(h) == pytest.approx((float(u(h)), float(w(h))), rel=1e-14)
        assert mod.neutral_curve(h) == pytest.approx(float(2 * c0(h) ** 2 / dh(h)), rel=1e-12)
    hc, amp, ac = mod.H_C, mod.AMPLITUDE, mod.A_C
    assert mod.neutral_curve(hc) == pytest.approx(ac, rel=1e-13)
    for eps in (0.5, 0.25, 1 / 16):
        assert mod.coexistence_curve(hc + eps * amp) == pytest.approx(ac * (1 - eps**2), rel=1e-13)
        assert mod.coexistence_curve(hc - eps * amp) == pytest.approx(ac * (1 - eps**2), rel=1e-13)
        assert mod.jam_velocity(eps) == pytest.approx(mod.C0 * (1 - eps**2 * mod.GAMMA_STAR))
    # plateaus of the kink-antikink state: h_c + eps A between the kinks, h_c - eps A outside
    eps, n_cars = 0.25, 1024  # long enough for the wide antikink to reach its plateau
    assert mod.kink_headway(n_cars / 2, eps, n_cars / 4, 3 * n_cars / 4) == pytest.approx(hc + eps * amp, abs=1e-3)
    assert mod.kink_headway(0.0, eps, n_cars / 4, 3 * n_cars / 4) == pytest.approx(hc - eps * amp, abs=1e-3)


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_growth_rate_matches_the_dispersion_series(name):
    mod = load_generated(name)
    theta = 1e-3
    series = sum(k * theta**j for j, k in enumerate(mod.DISPERSION))
    exact = mod.growth_rate(theta, mod.A_C, mod.H_C)
    assert abs(exact - series) < 1e-13  # next term is O(theta^5)
    assert mod.growth_rate(0.3, mod.A_C * 1.1, mod.H_C).real < 0  # above the neutral curve: stable
    assert mod.growth_rate(0.05, mod.A_C * 0.9, mod.H_C).real > 0  # below: long waves grow


def test_generated_module_imports_without_sympy():
    code = (
        "import sys, importlib.util\n"
        "sys.modules['sympy'] = None\n"
        f"spec = importlib.util.spec_from_file_location('g', {str(ROOT / 'generated' / 'gov_paper.py')!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "print(m.GAMMA_STAR)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().startswith("0.5741887")


def test_vectorisable_tanh_is_accurate_and_keeps_nan():
    """The emitted _tanh (derive/emit.py): at most 3.45 ulp against mpmath, 3 ulp against np.tanh
    on these points; the bound asserted is 4 ulp, over the whole line including subnormals."""
    mod = load_generated("gov_paper")
    x = np.concatenate([np.linspace(-25, 25, 40001), np.logspace(-320, 1.4, 3000), -np.logspace(-320, 1.4, 3000)])
    got = np.array([mod._tanh(v) for v in x])
    ref = np.tanh(x)
    assert np.max(np.abs(got - ref) / np.spacing(np.abs(ref))) <= 4
    assert np.array_equal(np.array([mod._tanh(-v) for v in x]), -got)  # exactly odd
    assert np.max(np.abs(got)) <= 1.0
    assert mod._tanh(0.0) == 0.0 and mod._tanh(40.0) == 1.0 and mod._tanh(-40.0) == -1.0
    assert mod._tanh(np.inf) == 1.0 and mod._tanh(-np.inf) == -1.0 and mod._tanh(5e-324) == 5e-324
    assert np.isnan(mod._tanh(float("nan")))


def test_tanh_against_mpmath_near_its_worst_case():
    """Where the kernel's rounding errors are largest (just above ln2/4, where 2^k = 2) and on a
    random sample of [0, 22], measured in ulps of the exact value."""
    mod = load_generated("gov_paper")
    rng = np.random.default_rng(20261214)
    x = np.concatenate([rng.uniform(0.17, 0.25, 1500), rng.uniform(0, 22, 1500)])
    with mpmath.workdps(40):
        err = [abs(mpmath.mpf(mod._tanh(v)) - mpmath.tanh(v)) / np.spacing(np.tanh(v)) for v in x]
    assert max(err) < 3.5


def test_tanh_rational_is_the_minimax_fit():
    """The rational of _tanh's reduced range is the (2,2) minimax fit of derive/tanh_fit.py."""
    from derive.codegen.tanh import _TANH_P, _TANH_Q
    from derive.codegen.tanh_fit import fit

    p, q, err = fit()
    assert err < 5e-18  # the approximation itself is exact to 0.04 ulp: all error is rounding
    assert float(p[0]) == float(_TANH_P[0]) == 1.0  # P(0) = 1 - 4.9e-18 is 1 in double
    for mine, fitted in zip(_TANH_P[1:] + _TANH_Q, p[1:] + q, strict=True):
        assert abs(mpmath.mpf(mine) - fitted) <= 1e-20


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_model_records_whether_it_is_the_papers(name):
    """The runtime (no sympy) uses this flag to show the paper's simulated numbers only beside the paper's model."""
    assert load_generated(name).MODEL["is_paper_model"] is (name == "gov_paper")
