"""Tests of runtime.granular.theory: h(u), S_k(tau) of (form), its spectrum, and what they say about alpha = 4/3.

Parameters: only kappa = D k^2 / eps matters (with l and D_G), so k = eps = 1 and D = kappa.
Tolerances are stated next to each check with the measured error or the size of the next
correction that sets them.
"""

from __future__ import annotations

import warnings

import mpmath
import numpy as np
import pytest
from scipy import integrate, special

from runtime.granular import theory as rt

FOUR_THIRDS, FIVE_THIRDS = 4.0 / 3.0, 5.0 / 3.0


def _quad(*args, **kwargs) -> float:
    with warnings.catch_warnings():  # QAWF reports slow cycles; the comparison below is the check
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        return integrate.quad(*args, **kwargs)[0]


def _h_quadpack(u: float, tau: float, q0: float = 2.0) -> float:
    """(h(u)) on the real axis: plain QUADPACK on [0, q0], QAWF (weight cos/sin) on the tails, s = Q^3 in the Q^3 one."""
    a = tau ** (-2.0 / 3.0)
    head = _quad(lambda q: 2 * np.sin(q * u + q**3 / 2) * np.sin(q**3 / 2) / (q**2 * (1 + a * q**2)), 0, q0, limit=500,
                 epsabs=1e-15, epsrel=1e-13)
    g1 = lambda q: 1 / (q**2 * (1 + a * q**2))  # noqa: E731
    tail1 = _quad(g1, q0, np.inf, epsabs=1e-15, epsrel=1e-13) if u == 0 else _quad(g1, q0, np.inf, weight="cos", wvar=u, epsabs=1e-15)
    gc = lambda s: np.cos(u * np.cbrt(s)) / (3 * s ** (4 / 3) * (1 + a * s ** (2 / 3)))  # noqa: E731
    gs = lambda s: np.sin(u * np.cbrt(s)) / (3 * s ** (4 / 3) * (1 + a * s ** (2 / 3)))  # noqa: E731
    s0 = q0**3
    tail2 = _quad(gc, s0, np.inf, weight="cos", wvar=1.0, epsabs=1e-15, limlst=200) - _quad(gs, s0, np.inf, weight="sin", wvar=1.0,
                                                                                            epsabs=1e-15, limlst=200)
    return head + tail1 - tail2


@pytest.fixture(scope="module")
def spectra() -> dict:
    """Spectra shared by the findings tests: {(kappa, l): (f, P, alpha)}."""
    grids = {(1.0, np.inf): np.geomspace(1e-2, 1e5, 141), (10.0, np.inf): np.geomspace(1e-3, 1e5, 241),
             (100.0, np.inf): np.geomspace(1e-2, 1e5, 211), (1e-3, np.inf): np.geomspace(1e-13, 1e-1, 241),
             (1e-4, 1.0): np.geomspace(1e-13, 1e4, 171)}
    out = {}
    for (kappa, length), f in grids.items():
        P = rt.spectrum(f, 1.0, kappa, 1.0, length)
        out[kappa, length] = (f, P, rt.local_exponent(f, P))
    return out


def _decades(f: np.ndarray, mask: np.ndarray) -> float:
    return float(np.log10(f[mask].max() / f[mask].min())) if mask.any() else 0.0


# --- h(0), h_inf, h(u; tau) ------------------------------------------------------------------


def test_h_zero_identity_and_the_papers_intermediate_integral():
    closed = np.pi / special.gamma(1 / 3)
    assert rt.h_zero() == pytest.approx(closed, rel=1e-15)
    # int_0^inf (1 - cos Q^3)/Q^2 = int_0^2 ... + 1/2 - int_8^inf cos(s) / (3 s^(4/3)) ds; QUADPACK asked for 1e-13
    direct = _quad(lambda q: (1 - np.cos(q**3)) / q**2, 0, 2, epsabs=1e-15, limit=200) + 0.5 - _quad(
        lambda s: 1 / (3 * s ** (4 / 3)), 8, np.inf, weight="cos", wvar=1.0)
    assert direct == pytest.approx(closed, rel=1e-10)
    # the paper's middle expression int_0^inf sin(x) x^(-1/3) dx: same value, = Gamma(2/3) sin(pi/3)
    middle = _quad(lambda x: np.sin(x) * x ** (-1 / 3), 0, 1, epsabs=1e-15)
    middle += _quad(lambda x: x ** (-1 / 3), 1, np.inf, weight="sin", wvar=1.0)
    assert middle == pytest.approx(closed, rel=1e-9)
    assert special.gamma(2 / 3) * np.sin(np.pi / 3) == pytest.approx(closed, rel=1e-14)


def test_h_infinity_closed_form():
    assert rt.h_infinity(0.0) == pytest.approx(rt.h_zero(), rel=1e-14)
    delta = 1e-6  # one-sided difference: error h''(0) delta / 2 ~ 4e-7
    assert (rt.h_infinity(delta) - rt.h_infinity(0.0)) / delta == pytest.approx(-np.pi / 3, abs=1e-6)
    edge, d = 3 ** (1 / 3), 1e-6  # the branches (t <= 1 closed form, t > 1 quadrature) join: a central difference
    # across the join is h'(edge) = -pi int_1^inf Ai to O(d^2) + round-off 1e-10; a branch offset eps would add eps / 3e-6
    slope = (rt.h_infinity(edge * (1 + d)) - rt.h_infinity(edge * (1 - d))) / (2 * edge * d)
    assert slope == pytest.approx(-np.pi * (1 / 3 - _quad(lambda s: special.airy(s)[0], 0, 1, epsrel=1e-13)), abs=1e-8)
    area = _quad(rt.h_infinity, 0, edge, epsrel=1e-13) + _quad(rt.h_infinity, edge, np.inf, epsrel=1e-13)
    assert area == pytest.approx(np.sqrt(3) / 4 * special.gamma(1 / 3), rel=1e-10)  # = int sin(Q^3)/Q^3 dQ


@pytest.mark.parametrize("u", [0.5, 3.0])
def test_h_infinity_matches_mpmath(u):
    t0 = mpmath.mpf(u) / mpmath.cbrt(3)
    ref = mpmath.pi * mpmath.cbrt(3) * mpmath.quad(lambda s: (s - t0) * mpmath.airyai(s), [t0, mpmath.inf])
    assert rt.h_infinity(u) == pytest.approx(float(ref), rel=1e-13)  # measured 1e-15


@pytest.mark.parametrize(("u", "tau"), [(0.0, 1e8), (0.3, 1.0), (2.0, 10.0), (0.0, 1e-3), (1.5, 0.01), (0.05, 1e3), (5.0, 1e-6),
                                        (0.7, 3e4), (0.0, 1.0)])
def test_h_function_matches_real_axis_quadpack(u, tau):
    # measured agreement ~1.5e-14; the brief asks for ~1e-8
    assert rt.h_function([u], tau)[0] == pytest.approx(_h_quadpack(u, tau), rel=1e-9, abs=1e-15)


def test_h_function_limits():
    tau = 1e12  # tau^(1/3) [h - h_inf] = -(pi/2) e^(-w) + O(tau^(-1/3)): relative next term ~ tau^(-2/3) = 1e-8
    u = np.array([0.0, 0.1, 1.0, 3.0])
    expected = rt.h_infinity(u) - np.pi / 2 * tau ** (-1 / 3) * np.exp(-u * tau ** (1 / 3))
    np.testing.assert_allclose(rt.h_function(u, tau), expected, rtol=0, atol=1e-7)
    tau = 1e-9  # h(0; tau) = (pi/6) tau^(2/3) (1 + O(tau^(2/3)))
    assert rt.h_function(0.0, tau) / tau ** (2 / 3) == pytest.approx(np.pi / 6, rel=1e-5)
    assert rt.h_function(np.zeros((2, 3)), 1.0).shape == (2, 3)
    with pytest.raises(ValueError):
        rt.h_function([-0.1], 1.0)
    with pytest.raises(ValueError):
        rt.h_function([0.1], 0.0)


# --- S_k(tau) ---------------------------------------------------------------------------------


@pytest.mark.parametrize("length", [5.0, np.inf])
def test_structure_factor_at_and_near_zero(length):
    kappa = 2.0
    a = kappa / 2
    s0 = 2 * (1 - np.exp(-a * length)) / a
    assert rt.structure_factor([0.0], 1.0, kappa, 1.0, length)[0] == pytest.approx(s0, rel=1e-15)
    tau = 1e-12  # S = S(0) + S'(0) tau + O(tau^(4/3)): relative correction to the slope ~ tau^(1/3) = 1e-4
    slope = (rt.structure_factor([tau], 1.0, kappa, 1.0, length)[0] - s0) / tau
    assert slope == pytest.approx(rt.initial_slope(1.0, kappa, 1.0, length), rel=1e-3)


@pytest.mark.parametrize("tau", [0.05, 2.0])
def test_structure_factor_matches_double_quadpack(tau):
    kappa, length = 2.0, 5.0
    a, b = kappa / 2, kappa / np.pi
    integrand = lambda w: np.exp(-a * w - b * tau ** (1 / 3) * _h_quadpack(w * tau ** (-1 / 3), tau))  # noqa: E731
    ref = 2 * _quad(integrand, 0, length, epsabs=1e-13, epsrel=1e-12, limit=200)
    assert rt.structure_factor([tau], 1.0, kappa, 1.0, length)[0] == pytest.approx(ref, rel=1e-10)  # measured 4e-15


@pytest.mark.parametrize(("kappa", "length"), [(0.01, np.inf), (1.0, np.inf), (100.0, np.inf), (1.0, 3.0)])
def test_structure_factor_decays_monotonically(kappa, length):
    tau = np.geomspace(1e-8, 1e12, 241)
    S = rt.structure_factor(tau, 1.0, kappa, 1.0, length)
    s0 = rt.structure_factor([0.0], 1.0, kappa, 1.0, length)[0]
    alive = S > 1e-250 * s0
    assert np.all(S <= s0) and np.all(np.diff(S[alive]) < 0)
    assert S[-1] < 1e-10 * s0


def test_centre_of_mass_diffusion_is_a_factor():
    tau = np.geomspace(1e-4, 1e3, 8)
    d_g = 0.3
    np.testing.assert_allclose(rt.structure_factor(tau, 1.0, 1.0, 1.0, 4.0, D_G=d_g),
                               np.exp(-d_g * tau) * rt.structure_factor(tau, 1.0, 1.0, 1.0, 4.0), rtol=1e-12)
    s0 = rt.structure_factor([0.0], 1.0, 1.0, 1.0, 4.0)[0]
    assert rt.initial_slope(1.0, 1.0, 1.0, 4.0, D_G=d_g) == pytest.approx(rt.initial_slope(1.0, 1.0, 1.0, 4.0) - d_g * s0, rel=1e-14)


# --- the transform ------------------------------------------------------------------------------


def _grid(t_max: float, per_decade: int = 40) -> np.ndarray:
    return np.concatenate([[0.0], np.geomspace(1e-12, t_max, int(per_decade * np.log10(t_max / 1e-12)))])


def test_cosine_transform_of_exponential():
    tau = _grid(60.0)
    f = np.geomspace(1e-3, 1e5, 41)
    P = rt.cosine_transform(tau, np.exp(-tau), -np.exp(-tau), f)
    np.testing.assert_allclose(P, 2 / (1 + (2 * np.pi * f) ** 2), rtol=1e-4)  # measured 1.8e-5 at 40 points per decade


def test_cosine_transform_of_a_two_thirds_cusp():
    # (1 - tau^(2/3)) e^(-tau): 2/(1 + w^2) - 2 Gamma(5/3) (1 + w^2)^(-5/6) cos((5/3) atan w); tail ~ w^(-5/3)
    tau = _grid(60.0)
    tp = np.where(tau > 0, tau, 1.0)
    S = np.where(tau > 0, 1 - tp ** (2 / 3), 1.0) * np.exp(-tau)
    dS = -(2 / 3) * tp ** (-1 / 3) * np.exp(-tau) - S
    dS[0] = (S[1] - S[0]) / tau[1]  # the first interval is 1e-12 long
    f = np.geomspace(1e-3, 1e5, 41)
    w = 2 * np.pi * f
    exact = 2 / (1 + w**2) - 2 * special.gamma(5 / 3) * (1 + w**2) ** (-5 / 6) * np.cos(5 / 3 * np.arctan(w))
    np.testing.assert_allclose(rt.cosine_transform(tau, S, dS, f), exact, rtol=1e-4)  # measured 1.1e-5


def test_cosine_transform_offset_and_smooth_tail():
    tau = _grid(5.0)
    f = np.geomspace(0.01, 1e3, 21)
    S, dS = np.exp(-tau), -np.exp(-tau)
    plain = rt.cosine_transform(tau, S, dS, f)
    np.testing.assert_allclose(rt.cosine_transform(tau, S - 7.0, dS, f, offset=7.0), plain, rtol=1e-10, atol=1e-14)
    # cut at tau = 5 (S = 7e-3): the step costs ~2 S(5) / w absolute, ~e^-5 w relative at high f;
    # the smooth tail keeps the continuation's oscillatory part
    exact = 2 / (1 + (2 * np.pi * f) ** 2)
    high = f >= 1.0
    smooth = rt.cosine_transform(tau, S, dS, f, smooth_tail=True)
    assert np.max(np.abs(plain[high] / exact[high] - 1)) > 0.1
    np.testing.assert_allclose(smooth[high], exact[high], rtol=1e-3)


def test_spectrum_matches_gauss_legendre_on_the_structure_factor():
    # independent of the Hermite-Filon rule and of the tau grid: 10-point Gauss-Legendre on panels
    # (geometric below tau = 1, width 0.5 up to 300, where S ~ 5e-10 S(0)) applied to S cos(w tau) directly
    kappa = 10.0
    edges = np.concatenate([[0.0], np.geomspace(1e-12, 1.0, 41), np.arange(1.5, 300.1, 0.5)])
    x, wx = np.polynomial.legendre.leggauss(10)
    lo, hi = edges[:-1, None], edges[1:, None]
    tau, wt = ((lo + hi) / 2 + (hi - lo) / 2 * x).ravel(), ((hi - lo) / 2 * wx).ravel()
    S = rt.structure_factor(tau, 1.0, kappa, 1.0, np.inf)
    f = np.array([0.1, 1.0, 3.0])
    ref = 2 * np.cos(2 * np.pi * np.outer(f, tau)) @ (wt * S)
    np.testing.assert_allclose(rt.spectrum(f, 1.0, kappa, 1.0, np.inf), ref, rtol=1e-5)


def test_spectrum_converged_in_the_tau_grid(spectra):
    f, P, _ = spectra[1.0, np.inf]
    n = int(80 * np.log10(1e6 / 1e-12))  # default: 40 per decade up to tau_max = 1e6
    np.testing.assert_allclose(rt.spectrum(f, 1.0, 1.0, 1.0, np.inf, tau_max=1e6, n_tau=n), P, rtol=5e-5)  # measured 6e-6


def test_local_exponent():
    f = np.geomspace(1e-2, 1e3, 30)
    np.testing.assert_allclose(rt.local_exponent(f, 3 * f**-1.5), 1.5, atol=1e-12)
    with pytest.raises(ValueError):
        rt.local_exponent(f, -(f**-1.5))


# --- findings: what (form) gives for alpha -------------------------------------------------------


@pytest.mark.parametrize(("kappa", "floor"), [(1.0, 0.98), (10.0, 0.95)])
def test_alpha_tends_to_two_not_four_thirds(spectra, kappa, floor):
    f, P, alpha = spectra[kappa, np.inf]
    c1 = -rt.initial_slope(1.0, kappa, 1.0, np.inf)
    ratio = P * (2 * np.pi * f) ** 2 / (2 * c1)  # -> 1 like f^(-1/3) (the tau^(4/3) term of S)
    assert floor < ratio[-1] < 1.0
    assert np.all(np.diff(ratio[f >= 1.0]) > 0)
    assert alpha[-1] > 1.98


@pytest.mark.parametrize(("kappa", "band", "bounds"), [(10.0, (3.0, 1e5), (1.75, 2.0)), (100.0, (20.0, 1e5), (1.85, 1.96))])
def test_infinite_system_has_no_four_thirds_range(spectra, kappa, band, bounds):
    f, _, alpha = spectra[kappa, np.inf]
    assert np.count_nonzero(np.diff(np.sign(alpha - FOUR_THIRDS))) == 1  # crosses 4/3 once, on the way up
    assert _decades(f, np.abs(alpha - FOUR_THIRDS) < 0.05) < 0.15
    inside = (f >= band[0]) & (f <= band[1])
    assert np.all((alpha[inside] > bounds[0]) & (alpha[inside] < bounds[1]))


def test_small_kappa_infinite_system_has_a_five_thirds_plateau(spectra):
    kappa = 1e-3
    f, P, alpha = spectra[kappa, np.inf]
    plateau = (f >= 1e-6) & (f <= 1e-2)
    assert np.all(np.abs(alpha[plateau] - FIVE_THIRDS) < 0.02)
    law = (f >= 1e-5) & (f <= 3e-3)
    np.testing.assert_allclose(P[law] / rt.spectrum_five_thirds(f[law], 1.0, kappa, 1.0), 1.0, atol=0.02)
    assert _decades(f, np.abs(alpha - FOUR_THIRDS) < 0.05) < 0.5  # only the crossover from white noise


def test_finite_small_system_has_a_four_thirds_window(spectra):
    kappa, length = 1e-4, 1.0  # kappa l << 1: h(u) -> h(0) for all w <= l once tau >> max(1, l^3)
    f, _, alpha = spectra[kappa, length]
    window = (f >= 1e-10) & (f <= 5e-4)  # tau_c^-1 = (kappa / Gamma(1/3))^3 = 5e-14 << f << min(1, l^-3)
    assert np.all(np.abs(alpha[window] - FOUR_THIRDS) < 0.02)
    assert alpha[np.argmin(np.abs(f - 0.1))] > 1.5 and alpha[-1] > 1.98  # and 2 beyond the window
    tau = np.geomspace(1e-2, 1e14, 17)  # there S is (result_sk) with S(0) = 2 l: differences O(kappa l)
    ratio = rt.structure_factor(tau, 1.0, kappa, 1.0, length) / rt.result_sk(tau, 1.0, kappa, 1.0, length)
    np.testing.assert_allclose(ratio, 1.0, atol=1e-4)


def test_result_sk_alone_gives_four_thirds():
    kappa = 1.0
    c = kappa / special.gamma(1 / 3)
    tau_c = c**-3
    tau = np.concatenate([[0.0], np.geomspace(1e-12 * tau_c, 1e7 * tau_c, 40 * 19)])
    S = rt.result_sk(tau, 1.0, kappa, 1.0)
    tp = np.where(tau > 0, tau, 1.0)
    dS = -c / 3 * tp ** (-2 / 3) * S
    dS[0] = (S[1] - S[0]) / tau[1]
    f = np.geomspace(1e3, 1e8, 21) / tau_c
    alpha = rt.local_exponent(f, rt.cosine_transform(tau, S - S[0], dS, f, offset=S[0], smooth_tail=True))
    assert np.all(np.abs(alpha - FOUR_THIRDS) < 0.02) and np.all(alpha < FOUR_THIRDS)  # approached from below


def test_result_sk_versus_form_for_an_infinite_system():
    kappa = 1.0
    assert rt.structure_factor([0.0], 1.0, kappa, 1.0, np.inf)[0] == pytest.approx(rt.result_sk(0.0, 1.0, kappa, 1.0), rel=1e-15)
    tau = np.array([40.9, 1e7, 1e8, 1e9])  # S(40.9) = S(0)/2
    ratio = rt.structure_factor(tau, 1.0, kappa, 1.0, np.inf) / rt.result_sk(tau, 1.0, kappa, 1.0)
    assert ratio[0] > 1.5  # (result_sk) is 45 % low where S has fallen to half
    gap = 1 - ratio[1:] / rt.late_time_ratio(1.0, kappa, 1.0)
    assert np.all(gap > 0) and gap[-1] < 0.015
    np.testing.assert_allclose(gap[:-1] / gap[1:], 10 ** (1 / 3), rtol=0.1)  # the gap closes like tau^(-1/3)
    assert rt.late_time_ratio(1.0, 1e-3, 1.0) == pytest.approx(3.0, rel=1e-6)
    assert 1.0 < rt.late_time_ratio(1.0, 30.0, 1.0) / (0.75 * np.exp(15.0)) < 1.1
