"""Linear relaxation theory of section 4 of the paper: h(u), S_k(tau), P_k(f), checked numerically.

Formulas (paper's labels)
-------------------------
The reduced equation (4), d_tau r - d_z^3 r = eps (d_z^2 - d_z^4) r + xi, is solved by (r_q); the
correlation (r-r), lambda_k = i k^3 - eps k^2 (1 + k^2), goes into phi(z, z', t) of (phi3), whose
two sums are (sum1) ~ 2 l |z - z'| and (sum2), the latter with lambda_k ~ i k^3 only. With the
sums turned into integrals the paper obtains

  (form)    S_k(tau) = 2 int_0^l dw exp[-D_G k^2 tau - (D k^2 / (2 eps)) w - (D k^2 / (pi eps)) tau^(1/3) h(u)],
            u = w tau^(-1/3),
  (h(u))    h(u) = int_0^inf dQ [cos(Q u) (1 - cos Q^3) + sin(Q u) sin Q^3] / (Q^2 (1 + tau^(-2/3) Q^2)),
  (h(0))    h(0) = int_0^inf (1 - cos Q^3) / Q^2 dQ = int_0^inf sin(x) / x^(1/3) dx = pi / Gamma(1/3)
            (the tau -> infinity limit, i.e. without the tau^(-2/3) Q^2 term),
  (result_sk) S_k(tau) = (4 eps / (D k^2)) exp[-(D k^2 / (eps Gamma(1/3))) tau^(1/3)],
  (spectrum)  P_k(f) = int dtau exp(i 2 pi f tau) S_k(|tau|) ~ f^(-alpha), alpha = 4/3 as f -> infinity.

Only kappa = D k^2 / eps, D_G k^2 and l enter: A = kappa / 2 and B = kappa / pi below are the
coefficients of w and of tau^(1/3) h(u) in (form).

Taken literally / interpreted
-----------------------------
* (form) as printed, including its coefficients. They follow from the paper's own steps with
  the lattice sums quoted before (sum1), l^2/3 - l and l^2/3 - l |z - z'|: these are the large-l
  forms of the sums for k_n = pi n / l (for k_n = 2 pi n / l the leading term would be l^2/12),
  for which sum_{n>=1} -> (l/pi) int dk. That turns (sum2) into (2 l / pi) tau^(1/3) h(u) and
  gives exactly the coefficient D k^2 / (pi eps) of (form), as (sum1) gives D k^2 / (2 eps).
* The 'x' in "u = x tau^(-1/3)" under (form) is read as the separation w = |z - z'| (the only
  variable of integration), so u >= 0 throughout. The sin(Q u) sin(Q^3) term is odd in z - z';
  (form) keeps it with u = +w tau^(-1/3) only, and so does this module. A version summed over
  both signs of z - z' is not computed here.
* Inside (h(u)) the Q^2 in 1 + tau^(-2/3) Q^2 is (tau^(1/3) k)^2 of the summation wave number,
  not the scattering wave number k of S_k. The small-tau expansion printed after (result_sk),
  "1 - (D k^2 / (eps Gamma(1/3))) k^2 tau^(1/3)", has one factor k^2 too many (a typo).

Closed forms used (derived here, checked in the tests)
------------------------------------------------------
* cos(Qu)(1 - cos Q^3) + sin(Qu) sin Q^3 = cos(Qu) - cos(Qu + Q^3).
* Both equalities of (h(0)) hold: substituting s = Q^3 and integrating by parts once gives
  int_0^inf sin(x) x^(-1/3) dx = Gamma(2/3) sin(pi/3), which equals pi / Gamma(1/3) by the
  reflection formula (= 1.17270...). There is no discrepancy to report.
* tau -> infinity: h''(u) = pi 3^(-1/3) Ai(3^(-1/3) u) for u > 0, hence with t = 3^(-1/3) u,
  h_inf(u) = pi 3^(1/3) int_t^inf (s - t) Ai(s) ds = pi 3^(1/3) [-Ai'(t) - t int_t^inf Ai],
  which gives h_inf(0) = pi / Gamma(1/3), h_inf'(0) = -pi/3 and int_0^inf h_inf du =
  int_0^inf sin(Q^3) / Q^3 dQ = (sqrt(3)/4) Gamma(1/3).
* Finite tau: tau^(1/3) [h(u; tau) - h_inf(u)] -> -(pi/2) exp(-w) as tau -> infinity (from the
  1 + tau^(-2/3) Q^2 factor); this does not vanish. For tau -> 0, h(0; tau) = (pi/6) tau^(2/3).
* tau -> 0 at fixed w > 0: tau^(1/3) h(u; tau) = (pi/2) exp(-w) tau + ..., so
  S_k(tau) = S_k(0) - c_1 tau + O(tau^(4/3)) with c_1 = B pi (1 - exp(-(A + 1) l)) / (A + 1) + D_G k^2 S_k(0)
  (c_1 = -:func:`initial_slope`), and P_k(f) (2 pi f)^2 / (2 c_1) -> 1: alpha -> 2 as f -> infinity.

Numerics
--------
* h(u; tau) and g(w, tau) = tau^(1/3) h(w tau^(-1/3); tau) are integrals of
  Re[e^(iQu) (1 - e^(iQ^3)) / (Q^2 (1 + a Q^2))], a = tau^(-2/3), whose integrand is analytic
  in 0 < arg Q < pi/3 (pole at arg Q = pi/2). The contour is rotated to arg Q = pi/6, where
  e^(iQ^3) decays like exp(-|Q|^3) and e^(iQu) like exp(-|Q| u / 2), and the integral is done
  by the trapezoidal rule in log|Q| (step 0.1, half-width of the strip of analyticity pi/6:
  error ~ exp(-pi^2 / (3 * 0.1)) ~ 5e-15 of the integrand's scale), from e^-18 below the
  smallest scale to e^12 above the largest. Against QUADPACK on the real axis (weight='cos' /
  'sin' for the tails) the agreement is ~1e-14 relative. Only u >= 0 is supported (for u < 0
  the rotation is not allowed), which is all (form) needs. Accuracy is absolute (~1e-14 h(0)),
  so exponentially small h(u) at large u is not resolved relative to itself.
* The w integral of (form) uses 12-point Gauss-Legendre panels on edges growing by 2 from
  1e-3 x min(tau^(1/3), 1, 1/A, l) to min(l, 50/A) (exp(-A w) < 2e-22 beyond). All g(w, tau) and
  d g / d tau come from one complex matrix product per block of tau. S - S(0) is summed with
  expm1 (accurate at small tau) and S itself directly (accurate where S << S(0)). Against a
  QUADPACK double integral: ~1e-15 relative.
* P_k(f) = 2 int_0^inf cos(2 pi f tau) S_k(tau) dtau on the grid {0} + geomspace(tau_min,
  tau_max, n_tau): S - S(0) and dS/dtau (computed analytically, not by differences) define a
  piecewise cubic Hermite interpolant that is integrated exactly against the cosine
  (:func:`cosine_transform`, Filon-type). Where 2 pi f h < 1 the moments come from their series;
  elsewhere by parts, with the value and slope terms of neighbouring intervals cancelled
  analytically, so the large nearly cancelling terms of the tail never enter. The constant
  S(0) is added analytically, and beyond tau_max the smooth continuation is kept by dropping the
  by-parts terms at tau_max (no artificial step). Cut-offs: tau_max (default: first power of 10
  with S < 1e-14 S(0)) and tau_min = 1e-12 (valid for f << 1 / tau_min). Accuracy: the
  transforms of exp(-tau) and (1 - tau^(2/3)) exp(-tau) are reproduced to ~2e-5 relative for
  1e-3 <= f <= 1e5 with 40 points per decade; for (form) doubling n_tau or refining the
  quadratures changes P by <= 2e-5 relative and alpha by <= 2e-5 (kappa = 1e-3 ... 1e3,
  f <= 1e5), and Gauss-Legendre quadrature of S cos(2 pi f tau) itself agrees to <= 4e-6
  (kappa = 10, f = 0.1 ... 3). A spectrum on 50 frequencies takes 0.3-0.7 s.

Findings (asserted in tests/test_relaxation_theory.py)
-----------------------------------------------------
D_G = 0 throughout: the paper uses 1/eps >> 1 to drop the D_G k^2 tau term ("the first term is
negligible"); with it, S only gains the factor exp(-D_G k^2 tau).
* (h(0)) is right, also its intermediate form int sin(x) / x^(1/3) dx. h(u; tau) -> h(0) needs
  tau >> 1 (the 1 + tau^(-2/3) Q^2 factor) and u << 1.
* The paper's regime, l -> infinity (used for the prefactor 4 eps / (D k^2)): the local exponent
  alpha(f) = -d ln P / d ln f of (form) has no 4/3 range for any kappa. The tau^(1/3) term of
  tau^(1/3) h(u) sits at w = 0 and covers only w <~ tau^(1/3), so the w integral smooths it out:
  S = S(0) - c_2 tau^(2/3) for 1 << tau << A^-3 and S = S(0) - c_1 tau for tau << 1.
  - alpha -> 2 as f -> infinity for every kappa, with P (2 pi f)^2 / (2 c_1) -> 1, slowly
    (like f^(-1/3)): kappa = 1: 0.99 at f = 1e5; kappa = 100: 0.76.
  - kappa >> 1 (1/eps >> 1 at fixed D k^2): alpha rises from 0 (white) to ~1.9 and then creeps to 2
    (kappa = 10: 1.60 at f = 1, 1.90 at f = 100, 1.99 at f = 1e5; kappa = 100: between 1.89 and 1.93
    for 30 <= f <= 1e5). It crosses 4/3 once, at f ~ 0.38 (kappa = 10), 3.8 (kappa = 100), and is
    within 0.05 of 4/3 over only 0.1 and 0.05 decade of f.
  - kappa << 1: an intermediate plateau alpha = 5/3, P = sqrt(3) Gamma(5/3) c_2 (2 pi f)^(-5/3),
    c_2 = 2 B (sqrt(3)/4) Gamma(1/3) (:func:`spectrum_five_thirds`), for (kappa/2)^3 << f << 1
    (kappa = 1e-3: alpha within 0.02 of 5/3 for 1e-6 <= f <= 1e-2, P within 2 % of the law for
    1e-5 <= f <= 3e-3). Below the plateau alpha again passes 4/3 within 0.05 over <= 0.46 decade.
* A finite system, kappa << 1 and kappa l << 1 (l << 2 eps / (D k^2)): then all w <= l satisfy
  w << tau^(1/3) once tau >> max(1, l^3), the paper's step h(u) -> h(0) is valid, and
  S = S(0) exp[-(kappa / Gamma(1/3)) tau^(1/3)], S(0) = 2 l (:func:`result_sk` with finite l; the
  printed (result_sk) is its l -> infinity form). Its transform has alpha -> 4/3 for
  f >> tau_c^-1 = (kappa / Gamma(1/3))^3, slowly from below: 1.30 at f tau_c = 1e2, 1.317 at 1e3,
  1.326 at 1e4. So (form) has an f^(-4/3) window tau_c^-1 << f << min(1, l^-3), then alpha -> 5/3
  (if l >> 1) and 2. kappa = 1e-4, l = 1: alpha within 0.02 of 4/3 for 3e-11 <= f <= 8e-4 (7.5
  decades); kappa = 1e-2, l = 1: for 2e-5 <= f <= 1.2e-3; kappa = 1e-4, l = 100: 2.9 decades.
  The paper's l -> infinity removes exactly this window.
* (result_sk) vs (form) at l = infinity: equal at tau = 0. For tau >> 1 (form) has the same
  stretched exponent but a different prefactor, S_form / S_result_sk -> R(kappa) =
  A int_0^inf exp(-kappa w / 6 + (kappa / 2) e^(-w)) dw (:func:`late_time_ratio`; from h_inf'(0) =
  -pi/3 and the -(pi/2) e^(-w) term): R(0.1) = 3.00, R(1) = 3.25, R(10) = 127, R -> 3 for
  kappa -> 0, R ~ (3/4) e^(kappa/2) for kappa >> 1. Where S has decayed to S(0)/2 the ratio is
  already 1.6 (kappa = 0.1), 1.8 (kappa = 1), 11 (kappa = 10).
* So (spectrum) "alpha = 4/3 as f -> infinity" is not what (form) gives: as f -> infinity alpha = 2.
  4/3 is an intermediate law, and only for a finite system with kappa l << 1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import integrate, special

__all__ = [
    "cosine_transform",
    "h_function",
    "h_infinity",
    "h_zero",
    "initial_slope",
    "late_time_ratio",
    "local_exponent",
    "result_sk",
    "spectrum",
    "spectrum_five_thirds",
    "structure_factor",
]

_ROT = np.exp(1j * np.pi / 6)  # contour arg Q = pi/6: centre of the strip 0 < arg Q < pi/3
_HX = 0.1  # trapezoid step in log|Q|
_LOW_MARGIN = 18.0  # integrand ~ |Q|^2 below the smallest scale: e^-36
_HIGH_MARGIN = 12.0  # integrand ~ |Q|^-3 above the largest scale: e^-36
_GL = np.polynomial.legendre.leggauss(12)
_PANEL_RATIO = 2.0
_W_DECAY = 50.0  # exp(-A w) is negligible beyond w = 50 / A
_TAIL_TOL = 1e-14  # default tau_max: S(tau_max) < _TAIL_TOL * S(0)
_TAU_MIN = 1e-12
_POINTS_PER_DECADE = 40
_SERIES_THETA = 1.0  # Filon moments from the series below omega h = 1, by parts above
_BLOCK = 512  # tau values per matrix product


def h_zero() -> float:
    """h(0) of (h(0)) in closed form: int_0^inf (1 - cos Q^3) / Q^2 dQ = pi / Gamma(1/3)."""
    return float(np.pi / special.gamma(1.0 / 3.0))


def _as_u(u: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(u, dtype=float)
    if np.any(~np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError("u = w tau^(-1/3) must be finite and >= 0 (w = |z - z'|)")
    return arr


def h_infinity(u: ArrayLike) -> NDArray[np.float64]:
    """tau -> infinity limit of (h(u)) (no tau^(-2/3) Q^2 term), u >= 0, via Airy functions.

    h_inf(u) = pi 3^(1/3) [-Ai'(t) - t int_t^inf Ai(s) ds], t = 3^(-1/3) u, with int_t^inf Ai =
    1/3 - int_0^t Ai by QUADPACK (scipy.special.itairy is only ~1e-8 accurate); for t > 1 the
    equivalent pi 3^(1/3) int_t^inf (s - t) Ai(s) ds is integrated instead, to avoid cancellation.
    """
    t = _as_u(u) * 3.0 ** (-1.0 / 3.0)
    ai = lambda s: special.airy(s)[0]  # noqa: E731
    out = np.empty(t.size)
    for i, ti in enumerate(t.ravel()):
        if ti <= 1.0:
            tail = 1.0 / 3.0 - integrate.quad(ai, 0.0, ti, epsabs=0.0, epsrel=1e-13)[0]
            out[i] = -special.airy(ti)[1] - ti * tail
        else:
            out[i] = integrate.quad(lambda s, t0=ti: (s - t0) * ai(s), ti, np.inf, epsabs=0.0, epsrel=1e-13)[0]
    return np.pi * 3.0 ** (1.0 / 3.0) * out.reshape(t.shape)


def _ray(scale_lo: float, scale_hi: float) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Nodes Q = r e^(i pi/6) and trapezoid weights (dQ = Q d ln r) covering [scale_lo, scale_hi]."""
    x = np.arange(np.log(scale_lo) - _LOW_MARGIN, np.log(scale_hi) + _HIGH_MARGIN + _HX, _HX)
    q = np.exp(x) * _ROT
    return q, _HX * q


def h_function(u: ArrayLike, tau: float) -> NDArray[np.float64]:
    """(h(u)) at finite tau > 0 for an array of u >= 0 (rotated contour, ~1e-13 relative)."""
    uu = _as_u(u)
    if not (np.isfinite(tau) and tau > 0):
        raise ValueError("tau must be finite and > 0; use h_infinity for tau -> infinity")
    a = tau ** (-2.0 / 3.0)
    cut = tau ** (1.0 / 3.0)  # the scale a^(-1/2) of 1 + a Q^2
    q, wq = _ray(min(1.0, cut), max(1.0, cut))
    kernel = -np.expm1(1j * q**3) / (q**2 * (1.0 + a * q**2)) * wq
    flat = np.real(np.exp(1j * np.outer(uu.ravel(), q)) @ kernel)
    return flat.reshape(uu.shape)


def _check_params(k: float, D: float, eps: float, length: float, D_G: float) -> None:
    if not (k > 0 and D > 0 and eps > 0 and length > 0 and D_G >= 0) or not all(np.isfinite(v) for v in (k, D, eps, D_G)):
        raise ValueError("need k, D, eps, l > 0 (l may be inf) and D_G >= 0")


def _coefficients(k: float, D: float, eps: float) -> tuple[float, float]:
    """A, B of (form): exponent -A w - B tau^(1/3) h(u)."""
    kappa = D * k**2 / eps
    return kappa / 2.0, kappa / np.pi


def _s_zero(A: float, length: float) -> float:
    """S_k(0) = 2 int_0^l exp(-A w) dw, l = length."""
    return float(-2.0 * np.expm1(-A * length) / A)


def _w_nodes(w_small: float, w_max: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    n = max(1, int(np.ceil(np.log(w_max / w_small) / np.log(_PANEL_RATIO))))
    edges = np.concatenate([[0.0], np.geomspace(w_small, w_max, n + 1)])
    t, wt = _GL
    lo, hi = edges[:-1, None], edges[1:, None]
    return ((lo + hi) / 2 + (hi - lo) / 2 * t).ravel(), ((hi - lo) / 2 * wt).ravel()


def _deviation_and_slope(tau: NDArray[np.float64], k: float, D: float, eps: float, length: float,
                         D_G: float) -> tuple[NDArray, NDArray, NDArray]:
    """For tau > 0: S_k(tau) - S_k(0) (with expm1: accurate at small tau), S_k(tau) itself (accurate
    relative to itself at large tau, where S(0) + deviation would cancel) and dS_k/dtau."""
    A, B = _coefficients(k, D, eps)
    w_max = min(length, _W_DECAY / A)
    w, ww = _w_nodes(1e-3 * min(tau.min() ** (1.0 / 3.0), 1.0, 1.0 / A, w_max), w_max)
    ww = ww * np.exp(-A * w)
    # k-variable (k = Q tau^(-1/3)): scales 1 and tau^(-1/3); g = Re int e^(ikw)(1 - e^(ik^3 tau))/(k^2(1+k^2)) dk
    kk, wk = _ray(min(1.0, tau.max() ** (-1.0 / 3.0)), max(1.0, tau.min() ** (-1.0 / 3.0)))
    phase_w = np.exp(1j * np.outer(w, kk))
    c_g = (wk / (kk**2 * (1.0 + kk**2)))[:, None]
    c_dg = (-1j * kk * wk / (1.0 + kk**2))[:, None]
    dev, direct, slope = np.empty_like(tau), np.empty_like(tau), np.empty_like(tau)
    for start in range(0, tau.size, _BLOCK):
        tb = tau[start : start + _BLOCK]
        em1 = np.expm1(1j * np.outer(kk**3, tb))  # e^(ik^3 tau) - 1, accurate for small k^3 tau
        g = np.real(phase_w @ (c_g * -em1))
        dg = np.real(phase_w @ (c_dg * (1.0 + em1)))
        exponent = -B * g - D_G * k**2 * tb
        dev[start : start + _BLOCK] = 2.0 * ww @ np.expm1(exponent)
        direct[start : start + _BLOCK] = 2.0 * ww @ np.exp(exponent)
        slope[start : start + _BLOCK] = 2.0 * ww @ (np.exp(exponent) * (-B * dg - D_G * k**2))
    return dev, direct, slope


def structure_factor(tau: ArrayLike, k: float, D: float, eps: float, l: float, D_G: float = 0.0) -> NDArray[np.float64]:  # noqa: E741
    """(form) for an array of tau >= 0, with u = w tau^(-1/3) (the paper's 'x' read as w = |z - z'|).

    l may be np.inf. S(0) = 2 (1 - exp(-A l)) / A exactly, A = D k^2 / (2 eps).
    """
    _check_params(k, D, eps, l, D_G)
    t = np.asarray(tau, dtype=float)
    if np.any(~np.isfinite(t)) or np.any(t < 0):
        raise ValueError("tau must be finite and >= 0")
    s0 = _s_zero(_coefficients(k, D, eps)[0], l)
    out = np.full(t.shape, s0)
    pos = t > 0
    if np.any(pos):
        dev, direct, _ = _deviation_and_slope(t[pos], k, D, eps, l, D_G)
        out[pos] = np.where(dev > -0.5 * s0, s0 + dev, direct)
    return out


def initial_slope(k: float, D: float, eps: float, l: float, D_G: float = 0.0) -> float:  # noqa: E741
    """dS_k/dtau at tau = 0+: -(B pi (1 - exp(-(A+1) l)) / (A+1) + D_G k^2 S(0)); P -> -2 S'(0) / (2 pi f)^2."""
    _check_params(k, D, eps, l, D_G)
    A, B = _coefficients(k, D, eps)
    return float(B * np.pi * np.expm1(-(A + 1.0) * l) / (A + 1.0) - D_G * k**2 * _s_zero(A, l))


def result_sk(tau: ArrayLike, k: float, D: float, eps: float, l: float = np.inf) -> NDArray[np.float64]:  # noqa: E741
    """(result_sk): S(0) exp[-(D k^2 / (eps Gamma(1/3))) tau^(1/3)], tau >= 0.

    l = inf (default) is the printed formula, S(0) = 4 eps / (D k^2). A finite l keeps the
    integral the paper took to l -> infinity: S(0) = 2 (1 - exp(-A l)) / A, the S_k(0) of (form).
    """
    t = np.asarray(tau, dtype=float)
    A, _ = _coefficients(k, D, eps)
    return _s_zero(A, l) * np.exp(-2.0 * A / special.gamma(1.0 / 3.0) * np.cbrt(t))


def late_time_ratio(k: float, D: float, eps: float) -> float:
    """lim_{tau -> inf} S_form / S_result_sk for D_G = 0, l = inf: A int_0^inf exp(-kappa w/6 + (kappa/2) e^(-w)) dw."""
    A, _ = _coefficients(k, D, eps)
    kappa = 2.0 * A
    # scaled by exp(-kappa/2) to avoid overflow, then restored
    val = integrate.quad(lambda w: np.exp(-kappa * w / 6.0 + kappa / 2.0 * np.expm1(-w)), 0.0, np.inf, epsabs=0.0, epsrel=1e-12)[0]
    return float(A * val * np.exp(kappa / 2.0))


def spectrum_five_thirds(f: ArrayLike, k: float, D: float, eps: float) -> NDArray[np.float64]:
    """Window law of (form) for kappa << 1, (kappa/2)^3 << f << 1: sqrt(3) Gamma(5/3) c_2 (2 pi f)^(-5/3)."""
    _, B = _coefficients(k, D, eps)
    c2 = 2.0 * B * np.sqrt(3.0) / 4.0 * special.gamma(1.0 / 3.0)
    return np.sqrt(3.0) * special.gamma(5.0 / 3.0) * c2 * (2.0 * np.pi * np.asarray(f, dtype=float)) ** (-5.0 / 3.0)


def _series_moments(theta: NDArray[np.float64]) -> list[NDArray[np.complex128]]:
    """int_0^1 t^n e^(i theta t) dt, n = 0..3, for |theta| < 1 (series, 30 terms)."""
    z = 1j * theta
    out = []
    for n in range(4):
        acc, term = np.zeros_like(z), np.ones_like(z)
        for m in range(30):
            acc += term / (n + m + 1)
            term = term * z / (m + 1)
        out.append(acc)
    return out


def _hermite_curvatures(t: NDArray, s: NDArray, ds: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """p'' at both ends and p''' of the cubic Hermite interpolant on each interval."""
    h, sa, sb, da, db = np.diff(t), s[:-1], s[1:], ds[:-1], ds[1:]
    p2_left = (6.0 * (sb - sa) - h * (4.0 * da + 2.0 * db)) / h**2
    p2_right = (-6.0 * (sb - sa) + h * (2.0 * da + 4.0 * db)) / h**2
    p3 = (12.0 * (sa - sb) + 6.0 * h * (da + db)) / h**3
    return p2_left, p2_right, p3


def _series_part(w: float, t: NDArray, s: NDArray, ds: NDArray, ser: NDArray) -> complex:
    """Sum over the intervals flagged ``ser`` of int p(t) e^(iwt) dt, by the moment series."""
    h, sa, sb, da, db = np.diff(t), s[:-1], s[1:], ds[:-1], ds[1:]
    m0, m1, m2, m3 = _series_moments(np.where(ser, w * h, 0.0))
    hermite = sa * (m0 - 3 * m2 + 2 * m3) + h * da * (m1 - 2 * m2 + m3) + sb * (3 * m2 - 2 * m3) + h * db * (m3 - m2)
    return complex(np.sum(np.where(ser, hermite * h * np.exp(1j * w * t[:-1]), 0.0)))


def _by_parts_part(w: float, t: NDArray, s: NDArray, ds: NDArray, curv: tuple[NDArray, NDArray, NDArray],
                   ser: NDArray) -> NDArray[np.complex128]:
    """Per-node terms of int p e^(iwt) = [e^(iwt) (p/(iw) - p'/(iw)^2 + p''/(iw)^3 - p'''/(iw)^4)] over the
    intervals not flagged ``ser``; p and p' are continuous, so between two such intervals only jumps remain."""
    iw, zero = 1j * w, np.zeros(1)
    p2_left, p2_right, p3 = curv
    end = np.concatenate([[False], ~ser]).astype(float)  # node is the right end of a by-parts interval
    start = np.concatenate([~ser, [False]]).astype(float)  # node is the left end of one
    node = (end - start) * (s / iw - ds / iw**2)
    node += (end * np.concatenate([zero, p2_right]) - start * np.concatenate([p2_left, zero])) / iw**3
    node -= (end * np.concatenate([zero, p3]) - start * np.concatenate([p3, zero])) / iw**4
    return node * np.exp(iw * t)


def cosine_transform(tau: ArrayLike, S: ArrayLike, dS: ArrayLike, f: ArrayLike, offset: float = 0.0,
                     smooth_tail: bool = False) -> NDArray[np.float64]:
    """2 int_tau[0]^tau[-1] cos(2 pi f t) [offset + S(t)] dt, S(t) the cubic Hermite interpolant of (S, dS).

    Exact for the interpolant. Intervals with 2 pi f h < 1 use the moment series; the others
    are integrated by parts, the value and slope terms shared by two such neighbours cancelled
    analytically, leaving only the jumps of the interpolant's 2nd and 3rd derivatives. A large
    constant part is best passed as ``offset`` (S then being the small deviation from it): it is
    added analytically instead of setting a round-off floor ~1e-16 offset / f.

    smooth_tail: where the last interval is integrated by parts (2 pi f h >= 1), drop the terms at
    tau[-1] (those of the offset included). They are minus the asymptotic series of the integral
    from tau[-1] to infinity of a function continuing smoothly, so the tail's oscillatory part is
    kept instead of an artificial step; the offset then counts as int_0^inf cos = 0 (Abel sense).
    """
    t, s, ds = (np.asarray(v, dtype=float) for v in (tau, S, dS))
    freq = np.asarray(f, dtype=float)
    if t.ndim != 1 or t.size < 2 or s.shape != t.shape or ds.shape != t.shape or np.any(np.diff(t) <= 0):
        raise ValueError("tau must be 1-D and strictly increasing, with S and dS of the same shape")
    if np.any(~(freq > 0)) or np.any(~np.isfinite(freq)):
        raise ValueError("f must be finite and > 0")
    curv = _hermite_curvatures(t, s, ds)
    out = np.empty(freq.size)
    for i, w in enumerate(2.0 * np.pi * freq.ravel()):
        ser = w * np.diff(t) < _SERIES_THETA
        node = _by_parts_part(w, t, s, ds, curv, ser)
        drop_end = smooth_tail and not ser[-1]
        if drop_end:
            node[-1] = 0.0
        const = np.sin(w * t[-1]) * (not drop_end) - np.sin(w * t[0])  # int of the offset
        out[i] = 2.0 * ((_series_part(w, t, s, ds, ser) + np.sum(node)).real + offset * const / w)
    return out.reshape(freq.shape)


def _auto_tau_max(k: float, D: float, eps: float, length: float, D_G: float) -> float:
    candidates = 10.0 ** np.arange(0, 41)
    S = structure_factor(np.concatenate([[0.0], candidates]), k, D, eps, length, D_G)
    below = np.nonzero(S[1:] < _TAIL_TOL * S[0])[0]
    if below.size == 0:
        raise ValueError("S_k(tau) has not decayed by tau = 1e40; pass tau_max explicitly")
    return float(candidates[below[0]])


def spectrum(f: ArrayLike, k: float, D: float, eps: float, l: float, D_G: float = 0.0,  # noqa: E741
             tau_max: float | None = None, n_tau: int | None = None, tau_min: float = _TAU_MIN) -> NDArray[np.float64]:
    """P_k(f) = 2 int_0^inf cos(2 pi f tau) S_k(tau) dtau of (form), f > 0 (see module docstring).

    tau grid: 0 and geomspace(tau_min, tau_max, n_tau); defaults: tau_max = first power of 10 where
    S < 1e-14 S(0), n_tau = 40 points per decade. Valid for f << 1 / tau_min.
    """
    _check_params(k, D, eps, l, D_G)
    t_max = _auto_tau_max(k, D, eps, l, D_G) if tau_max is None else float(tau_max)
    if not (0 < tau_min < t_max < np.inf):
        raise ValueError("need 0 < tau_min < tau_max < inf")
    n = int(np.ceil(_POINTS_PER_DECADE * np.log10(t_max / tau_min))) + 1 if n_tau is None else int(n_tau)
    if n < 2:
        raise ValueError("n_tau must be >= 2")
    tau = np.geomspace(tau_min, t_max, n)
    dev, _, dS = _deviation_and_slope(tau, k, D, eps, l, D_G)
    dev_all = np.concatenate([[0.0], dev])
    dS_all = np.concatenate([[initial_slope(k, D, eps, l, D_G)], dS])
    s0 = _s_zero(_coefficients(k, D, eps)[0], l)
    return cosine_transform(np.concatenate([[0.0], tau]), dev_all, dS_all, f, offset=s0, smooth_tail=True)


def local_exponent(f: ArrayLike, P: ArrayLike) -> NDArray[np.float64]:
    """alpha(f) = -d ln P / d ln f (second-order finite differences on the given, increasing f)."""
    ff, pp = np.asarray(f, dtype=float), np.asarray(P, dtype=float)
    if ff.ndim != 1 or ff.size < 3 or pp.shape != ff.shape or np.any(np.diff(ff) <= 0) or np.any(ff <= 0):
        raise ValueError("f must be 1-D, positive and strictly increasing (>= 3 points), P of the same shape")
    if np.any(pp <= 0):
        raise ValueError("P must be > 0 to take a logarithmic derivative")
    return -np.gradient(np.log(pp), np.log(ff), edge_order=2)
