"""Independent numerical checks of a derivation: the VERIFICATION record.

None of these reuses the symbolic algebra it checks:

* model derivatives by mpmath's numerical differentiation of U and V themselves (not
  sympy's derivatives), then c0, D_h, a_c, beta, eta, rho_ij and A recomputed from them;
* the neutral curve and the dispersion coefficients from the eigenvalues of the linearised
  ring lattice (a 2N x 2N matrix, numpy), fitted in the phase theta = 2 pi m / N;
* the C_mn from the exact lattice N[r] on a smooth profile, at two scales: the series
  truncated at order 5 must leave a residual of order 6;
* theta_pm and Phi0 as residuals of eq. (steady) and of the adjoint equation, by mpmath
  differentiation; I_n by mpmath quadrature against the Gamma form;
* gamma_pm and gamma* by direct quadrature of the solvability integrals (Phi0, M[R0]) and
  (Phi0, 1), then solving the two-kink system numerically.

Each entry records the residual, the tolerance and the method. A residual above its
tolerance raises :class:`VerificationError`, and nothing is written.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mpmath
import numpy as np
import scipy.sparse as sps
import sympy as sp
from scipy.optimize import brentq
from scipy.sparse.linalg import eigs

from .errors import VerificationError
from .granular import GranularDerivation
from .model import H
from .traffic import WORKING_DPS, TrafficDerivation

RING_SIZE = 64
RING_MODES = 6
LONG_RING = 4096


def _record(out: dict, name: str, residual, tolerance: float, method: str) -> None:
    out[name] = {"residual": float(residual), "tolerance": tolerance, "method": method}


def _rel(x, y):
    return abs(x - y) / max(abs(y), mpmath.mpf(10) ** (-30))


def verify_traffic(der: TrafficDerivation) -> dict[str, dict]:
    """Run every check; return the VERIFICATION record or raise VerificationError."""
    out: dict[str, dict] = {}
    with mpmath.workdps(WORKING_DPS):
        _check_critical(der, out)
        _check_kink_constants(der, out)
        _check_lattice_spectrum(_traffic_lattice(der), der.generic.dispersion, der.constants["A_C"], der.constants["H_C"], out)
        _check_nonlinear(der, out)
        _check_kink_solution(der, out)
        _check_solvability(der, out)
    return _accept(der, out)


def _accept(der, out: dict[str, dict]) -> dict[str, dict]:
    """Store the record on the derivation, or raise VerificationError naming every failed check."""
    failed = {k: v for k, v in out.items() if not v["residual"] <= v["tolerance"]}
    if failed:
        lines = "; ".join(f"{k}: residual {v['residual']:.3g} > {v['tolerance']:.3g}" for k, v in failed.items())
        raise VerificationError(f"{der.model.source}: independent checks failed: {lines}")
    der.verification = out
    return out


_LAST_MODEL: list = [None, None]  # [model, (U, V)]: holding the model keeps the cache entry unambiguous


def _model_functions(der: TrafficDerivation):
    """U and V as mpmath functions, lambdified once per model (every check uses them)."""
    if _LAST_MODEL[0] is not der.model:
        _LAST_MODEL[:] = [der.model, (sp.lambdify(H, der.U, "mpmath"), sp.lambdify(H, der.V, "mpmath"))]
    return _LAST_MODEL[1]


def _check_critical(der: TrafficDerivation, out: dict) -> None:
    c = der.constants
    _record(out, "H_C: |(UV)''(h_c)| by mpmath.diff", der.critical.residual, 1e-25,
            "numerical second derivative of U*V at h_c")
    hc = der.critical.closed_form
    if hc is not None:
        _record(out, "H_C: closed form vs numeric root", _rel(mpmath.mpf(str(sp.N(hc, WORKING_DPS))), c["H_C"]),
                1e-30, "closed form evaluated to 40 digits against the bracketed root")


def _check_kink_constants(der: TrafficDerivation, out: dict) -> None:
    """Recompute the constants from mpmath.diff derivatives of U and V (no sympy algebra)."""
    c = der.constants
    u, v = _model_functions(der)
    h0 = c["H_C"]
    du = [mpmath.diff(u, h0, k) for k in range(5)]
    dv = [mpmath.diff(v, h0, k) for k in range(5)]

    def uv(n):
        return sum(mpmath.binomial(n, k) * du[k] * dv[n - k] for k in range(n + 1))

    def dh(n):
        return sum(mpmath.binomial(n, k) * (du[k + 1] * dv[n - k] - du[k] * dv[n - k + 1]) for k in range(n + 1))

    c0, abs3 = uv(1), -uv(3)
    expected = {
        "C0": c0,
        "A_C": 2 * uv(1) ** 2 / dh(0),
        "BETA": 3 * dh(1) / (2 * mpmath.sqrt(c0 * abs3)),
        "ETA": c0 / (mpmath.sqrt(6) * dh(0)),
        "RHO23": 3 * mpmath.sqrt(6) * du[1] * dv[1] / mpmath.sqrt(c0 * abs3),
        "RHO32": mpmath.sqrt(mpmath.mpf(3) / 2) * dh(2) / abs3,
        "RHO41": mpmath.sqrt(3 * c0) * uv(4) / (2 * mpmath.sqrt(2 * abs3**3)),
        "AMPLITUDE": mpmath.sqrt(6 * c["GAMMA_STAR"] * c0 / abs3),
    }
    for name, value in expected.items():
        dev = abs(c[name] - value) if abs(value) < 1e-20 else _rel(c[name], value)
        _record(out, f"{name}: from mpmath.diff derivatives", dev, 1e-20,
                "formula after eq. (M) / eq. (neutral) with numerically differentiated U, V")


@dataclass(frozen=True)
class _Lattice:
    """A family's linearised ring lattice, dv_n = A (r_{n+1} - r_n) + B (r_n - r_{n-1}) - rate v_n.

    Both families have this form (traffic: A = a U'V, B = a U V', rate = a; granular:
    A = zeta U'/2 + T phi'', B = zeta U'/2 - T phi'', rate = zeta), so one set of lattice
    checks serves both. Everything is built from mpmath.diff of the model's own functions.
    """

    control: str  # the parameter that crosses the neutral curve: "a" or "T"
    coefficients: Callable  # (p, h) -> (A, B, rate) as floats
    c0: Callable  # h -> c0 (mpf)
    neutral: Callable  # h -> p_n(h) (mpf) or None where there is no neutral curve
    dispersion_values: Callable  # (p, h) -> {linear.a, linear.c0, linear.D: value}


def _traffic_lattice(der: TrafficDerivation) -> _Lattice:
    from . import linear

    u, v = _model_functions(der)

    def c0(h):
        return mpmath.diff(lambda x: u(x) * v(x), h)

    def hirota(h):
        return mpmath.diff(u, h) * v(h) - u(h) * mpmath.diff(v, h)

    def neutral(h):
        c, d = c0(h), hirota(h)
        return 2 * c**2 / d if c > 0 and d > 0 else None

    return _Lattice(
        "a",
        lambda a, h: (a * float(mpmath.diff(u, h) * v(h)), a * float(u(h) * mpmath.diff(v, h)), a),
        c0, neutral,
        lambda a, h: {linear.a: a, linear.c0: c0(h), linear.D: hirota(h)},
    )


def _granular_lattice(der: GranularDerivation) -> _Lattice:
    from . import linear

    u, phi = sp.lambdify(H, der.U, "mpmath"), sp.lambdify(H, der.phi, "mpmath")
    zeta = float(der.constants["ZETA"])

    def c0(h):
        return mpmath.diff(u, h)

    def phi2(h):
        return mpmath.diff(phi, h, 2)

    def coefficients(t, h):
        half, stiff = zeta * float(c0(h)) / 2, t * float(phi2(h))
        return half + stiff, half - stiff, zeta

    def neutral(h):
        c, p = c0(h), phi2(h)
        return c**2 / p if c > 0 and p > 0 else None

    return _Lattice("T", coefficients, c0, neutral,
                    lambda t, h: {linear.a: zeta, linear.c0: c0(h), linear.D: 2 * t * phi2(h) / zeta})


def _ring_matrix(lat: _Lattice, p: float, h, n: int) -> sps.csc_matrix:
    """The linearised ring lattice in (r, v) form, 2n x 2n, sparse."""
    ahead, behind, rate = lat.coefficients(p, h)
    idx = np.arange(n)
    rows = np.concatenate([idx, n + idx, n + idx, n + idx, n + idx])
    cols = np.concatenate([n + idx, (idx + 1) % n, idx, (idx - 1) % n, n + idx])
    vals = np.concatenate([np.ones(n), np.full(n, ahead), np.full(n, behind - ahead), np.full(n, -behind), np.full(n, -rate)])
    return sps.csc_matrix((vals, (rows, cols)), shape=(2 * n, 2 * n))


def _ring_eigenvalues(lat: _Lattice, p: float, h) -> np.ndarray:
    """All eigenvalues of the RING_SIZE-particle ring (dense numpy.linalg.eigvals)."""
    return np.linalg.eigvals(_ring_matrix(lat, p, h, RING_SIZE).toarray())


def _fit_long_waves(lat: _Lattice, p: float, h) -> list[float]:
    """k1/i, k2, k3/i, k4 fitted to the slowest eigenvalues of a LONG_RING-particle ring.

    The modes theta_m = 2 pi m / LONG_RING (m = 1..6) lie far inside the radius of
    convergence of the long-wave series (|theta| ~ rate/(4 c0)); each eigenvalue is found by
    shift-invert (scipy.sparse.linalg.eigs) near i c0 theta_m, c0 by numerical differentiation.
    """
    jac = _ring_matrix(lat, p, h, LONG_RING).astype(complex)  # a complex shift needs a complex operator
    c0 = float(lat.c0(h))
    th = 2 * np.pi * np.arange(1, 7) / LONG_RING
    start = np.linspace(1.0, 2.0, 2 * LONG_RING).astype(complex)  # a fixed ARPACK start: reproducible residuals
    sig = np.array([eigs(jac, k=1, sigma=1j * c0 * t, v0=start, return_eigenvectors=False, tol=0)[0] for t in th])
    re = np.linalg.lstsq(np.stack([th**2, th**4, th**6], axis=1), sig.real, rcond=None)[0]
    im = np.linalg.lstsq(np.stack([th, th**3, th**5], axis=1), sig.imag, rcond=None)[0]
    return [im[0], re[0], im[1], re[1]]


def _slow_branch(lat: _Lattice, p: float, h) -> tuple[np.ndarray, np.ndarray]:
    """Phases theta_m and the matrix eigenvalues of the slow branch for modes m = 1..RING_MODES."""
    eig = _ring_eigenvalues(lat, p, h)
    c0 = float(lat.c0(h))
    thetas = 2 * np.pi * np.arange(1, RING_MODES + 1) / RING_SIZE
    return thetas, np.array([eig[np.argmin(np.abs(eig - 1j * c0 * t))] for t in thetas])


def _exact_sigma_plus(a, c0, dh, th):
    """Eq. (sigmapm) evaluated in mpmath (the principal square root is the slow branch)."""
    return -a / 2 + mpmath.sqrt(a**2 / 4 - a * dh * (1 - mpmath.cos(th)) + 1j * a * c0 * mpmath.sin(th))


def _check_lattice_spectrum(lat: _Lattice, dispersion: list[sp.Expr], p_c, h_c, out: dict) -> None:
    """Ring eigenvalues against eq. (sigmapm); the finite-ring neutral point against eq. (neutral-con)."""
    from . import linear

    p_name = lat.control
    for label, h in (("h_c", h_c), ("h_c - 0.2", h_c - mpmath.mpf("0.2")), ("h_c + 0.2", h_c + mpmath.mpf("0.2"))):
        p_n = lat.neutral(h)
        if p_n is None:
            continue

        # eq. (neutral-con) for the longest wave theta_1 = 2 pi / N: p* = p_n cos^2(theta_1 / 2), in both families
        def growth(p, h=h):
            _, slow = _slow_branch(lat, p, h)
            return slow[0].real

        p_star = brentq(growth, 0.8 * float(p_n), 1.2 * float(p_n), xtol=1e-14, rtol=1e-14)
        expected = float(p_n) * np.cos(np.pi / RING_SIZE) ** 2
        _record(out, f"neutral curve at {label}: ring neutral point vs {p_name}_n cos^2(pi/N)", abs(p_star - expected) / expected,
                1e-9, f"brentq on the slowest eigenvalue of the {RING_SIZE}-particle ring matrix (numpy.linalg.eigvals)")
    p_test = float(p_c) * 0.75
    eig = _ring_eigenvalues(lat, p_test, h_c)
    at_test = lat.dispersion_values(p_test, h_c)
    worst = 0.0
    for m in range(1, RING_MODES + 1):
        predicted = complex(_exact_sigma_plus(at_test[linear.a], at_test[linear.c0], at_test[linear.D], 2 * mpmath.pi * m / RING_SIZE))
        nearest = eig[np.argmin(np.abs(eig - predicted))]
        worst = max(worst, abs(nearest - predicted) / abs(predicted))
    _record(out, f"sigma_+ (eq. sigmapm) vs ring eigenvalues at {p_name} = 3/4 {p_name}_c", worst, 1e-10,
            f"modes m = 1..{RING_MODES}: distance to the nearest eigenvalue of the {RING_SIZE}-particle ring matrix")
    taylor = mpmath.taylor(lambda th: _exact_sigma_plus(mpmath.mpf(at_test[linear.a]), at_test[linear.c0], at_test[linear.D], th), 0, 4)
    for j in range(1, 5):
        series = complex(sp.N(dispersion[j].subs(at_test), 30))
        ref = complex(taylor[j])
        _record(out, f"dispersion k{j} at {p_name} = 3/4 {p_name}_c vs mpmath.taylor of eq. (sigmapm)",
                abs(series - ref) / abs(ref), 1e-13, "numerical Taylor coefficients at 40 digits, compared in double")
    for label, p_fit in ((f"{p_name} = 3/4 {p_name}_c", p_test), (f"{p_name} = {p_name}_c", float(p_c))):
        fitted = _fit_long_waves(lat, p_fit, h_c)
        values = lat.dispersion_values(p_fit, h_c)
        for j, fit in enumerate(fitted, start=1):
            exact = complex(sp.N(dispersion[j].subs(values), 30))
            exact = exact.imag if j % 2 else exact.real
            scale = max(abs(exact), float(values[linear.c0] ** 2 / values[linear.a]))  # k2 = c0^2/a - D/2 vanishes at p_c
            _record(out, f"dispersion k{j} at {label} vs {LONG_RING}-particle ring eigenvalues", abs(fit - exact) / scale,
                    1e-5, "lstsq fit of 6 shift-invert eigenvalues (scipy.sparse.linalg.eigs) of the ring matrix")


def _check_nonlinear(der: TrafficDerivation, out: dict) -> None:
    """Exact lattice N[r]/a on r = delta f(x) against the series; the residual must be O(6)."""
    from .nonlinear import d, s

    u, v = _model_functions(der)
    h0 = der.constants["H_C"]
    u1, v0, u0, v1 = mpmath.diff(u, h0), v(h0), u(h0), mpmath.diff(v, h0)
    values = der.derivatives
    series_terms = der.generic.nonlinear.terms

    def profile(x):
        return mpmath.sin(x) + mpmath.cos(2 * x) / 2 + mpmath.sin(3 * x + 1) / 3

    x0 = mpmath.mpf("0.3")
    derivs = [mpmath.diff(profile, x0, k) for k in range(len(d))]

    def residual(scale):
        delta = spacing = scale
        r = lambda x: delta * profile(x)  # noqa: E731
        rp, rc, rm = r(x0 + spacing), r(x0), r(x0 - spacing)
        exact = (u(h0 + rp) * v(h0 + rc) - u(h0 + rc) * v(h0 + rm) - u1 * v0 * (rp - rc) - u0 * v1 * (rc - rm))
        approx = 0
        for (_, n), p in series_terms.items():
            subs = {d[k]: delta * derivs[k] for k in range(len(d))}
            coeff_poly = sp.lambdify(sorted(p.free_symbols, key=str), p, "mpmath")
            args = [values[sym] if sym in values else subs[sym] for sym in sorted(p.free_symbols, key=str)]
            approx += spacing**n * coeff_poly(*args)
        return abs(exact - approx), abs(exact)

    with mpmath.workdps(80):
        r1, n1 = residual(mpmath.mpf(10) ** -6)
        r2, _ = residual(mpmath.mpf(10) ** -6 / 2)
        order = mpmath.log(r1 / r2, 2)
    _record(out, "C_mn: residual order of the truncated series (expect 6)", abs(order - 6), 0.2,
            "exact lattice N[r]/a on r = delta f(x), delta = s = 1e-6 and 5e-7, 80 digits")
    # at h_c, C21 = 0 makes N[r] O(scale^4), so the O(scale^6) residual is O(scale^2) = 1e-12 of it
    _record(out, "C_mn: relative residual at delta = s = 1e-6", r1 / n1, 1e-10,
            "series through m + n = 5 against the exact lattice expression")
    del s


def _check_kink_solution(der: TrafficDerivation, out: dict) -> None:
    c = der.constants
    beta = c["BETA"]
    for name, th in (("THETA_PLUS", c["THETA_PLUS"]), ("THETA_MINUS", c["THETA_MINUS"])):
        def R(x, th=th):
            return mpmath.tanh(th * x)

        def Phi(x, th=th):
            return mpmath.sech(th * x) ** (1 / th**2)

        worst_r = worst_p = mpmath.mpf(0)
        for x in (mpmath.mpf("-1.3"), mpmath.mpf("0.4"), mpmath.mpf("2.1")):
            r0, r1, r2 = R(x), mpmath.diff(R, x), mpmath.diff(R, x, 2)
            worst_r = max(worst_r, abs(r2 - r0**3 + r0 + 2 * beta * r0 * r1))
            p0, p1, p2 = Phi(x), mpmath.diff(Phi, x), mpmath.diff(Phi, x, 2)
            worst_p = max(worst_p, abs(p2 + p0 - 3 * r0**2 * p0 - 2 * beta * r0 * p1))
        _record(out, f"{name}: residual of eq. (steady) for tanh(theta z)", worst_r, 1e-25,
                "R'' - R^3 + R + beta (R^2)' at three points, mpmath.diff")
        _record(out, f"{name}: adjoint zero mode Phi0 residual", worst_p, 1e-25,
                "Phi'' + Phi - 3 R^2 Phi - 2 beta R Phi' at three points, mpmath.diff")
        sign = "PLUS" if name == "THETA_PLUS" else "MINUS"
        for n in range(3):
            quad = mpmath.quad(lambda x, n=n, th=th: mpmath.sech(x) ** (1 / th**2 + 2 * n), [-mpmath.inf, 0, mpmath.inf])
            _record(out, f"I{n}_{sign}: quadrature vs Gamma form", _rel(c[f"I{n}_{sign}"], quad), 1e-25,
                    "mpmath.quad of sech^(1/theta^2 + 2n)")


def _solvability_integrals(th, c):
    """(Phi0, M0), (Phi0, M1) and (Phi0, 1) for tanh(th z), by quadrature with numeric derivatives."""
    def R(x):
        return mpmath.tanh(th * x)

    def Phi(x):
        return mpmath.sech(th * x) ** (1 / th**2)

    def m0(x):
        r0, r1, r3 = R(x), mpmath.diff(R, x), mpmath.diff(R, x, 3)
        return (c["RHO23"] * r1**2 - c["RHO32"] * 3 * r0**2 * r1 - c["RHO41"] * r0**4 - (4 * r1 + r3) / (4 * c["ETA"]))

    def m1(x):
        return 2 * mpmath.diff(R, x) / (4 * c["ETA"])

    span = [-mpmath.inf, -2, 0, 2, mpmath.inf]
    with mpmath.workdps(25):
        a = mpmath.quad(lambda x: Phi(x) * m0(x), span)
        b = mpmath.quad(lambda x: Phi(x) * m1(x), span)
        n = mpmath.quad(Phi, span)
    return a, b, n


def _check_solvability(der: TrafficDerivation, out: dict) -> None:
    c = der.constants
    a_p, b_p, n_p = _solvability_integrals(c["THETA_PLUS"], c)
    a_m, b_m, n_m = _solvability_integrals(c["THETA_MINUS"], c)
    _record(out, "GAMMA_PLUS: -(Phi0,M1)/(Phi0,M0) by quadrature", _rel(c["GAMMA_PLUS"], -b_p / a_p), 1e-15,
            "mpmath.quad of the solvability integrals with mpmath.diff derivatives")
    _record(out, "GAMMA_MINUS: -(Phi0,M1)/(Phi0,M0) by quadrature", _rel(c["GAMMA_MINUS"], -b_m / a_m), 1e-15,
            "mpmath.quad of the solvability integrals with mpmath.diff derivatives")
    # two kinks, one integration constant: k n_pm + a_pm + b_pm / gamma = 0
    k, inv_g = mpmath.lu_solve(mpmath.matrix([[n_p, b_p], [n_m, b_m]]), mpmath.matrix([-a_p, -a_m]))
    _record(out, "GAMMA_STAR: two-kink solvability system by quadrature", _rel(c["GAMMA_STAR"], 1 / inv_g), 1e-15,
            "shared integration constant eliminated numerically (mpmath.lu_solve)")
    del k


def verify_granular(der: GranularDerivation) -> dict[str, dict]:
    """The granular family's checks; return the VERIFICATION record or raise VerificationError."""
    out: dict[str, dict] = {}
    c = der.constants
    with mpmath.workdps(WORKING_DPS):
        label = der.critical.label
        _record(out, f"H_C: |{label}(h_c)| by mpmath.diff", der.critical.residual, 1e-25,
                "numerical second derivative of U at h_c")
        hc = der.critical.closed_form
        if hc is not None:
            _record(out, "H_C: closed form vs numeric root", _rel(mpmath.mpf(str(sp.N(hc, WORKING_DPS))), c["H_C"]),
                    1e-30, "closed form evaluated to 40 digits against the bracketed root")
        u, phi = sp.lambdify(H, der.U, "mpmath"), sp.lambdify(H, der.phi, "mpmath")
        h0 = c["H_C"]
        c0, phi2 = mpmath.diff(u, h0), mpmath.diff(phi, h0, 2)
        for name, value in (("C0", c0), ("PHI2", phi2), ("T_C", c0**2 / phi2), ("U3", mpmath.diff(u, h0, 3))):
            _record(out, f"{name}: from mpmath.diff derivatives", _rel(c[name], value), 1e-20,
                    "numerically differentiated U and phi at h_c")
        lattice = _granular_lattice(der)
        _check_lattice_spectrum(lattice, der.generic.dispersion, c["T_C"], h0, out)
        _check_reduced_equation(der, out)
    return _accept(der, out)


def _check_reduced_equation(der: GranularDerivation, out: dict) -> None:
    """Eq. (4) against the exact eq. (sigmapm) at T = T_c (1 + nu): the scaled growth rate
    lambda_k = (sigma_+(theta = b k) - i c0 theta)/s must approach -i k^3 - eps k^2 (1 + k^2)
    (e^{+ikz} convention; the paper's e^{-ikz} flips the sign of i k^3) with an error O(nu)."""
    c = der.constants
    zeta, c0, d_c = c["ZETA"], c["C0"], c["D_C"]

    def worst(nu):
        b, s, eps = c["Z_COEFF"] * mpmath.sqrt(nu), c["TAU_COEFF"] * nu**1.5, c["EPS_COEFF"] * mpmath.sqrt(nu)
        err = mpmath.mpf(0)
        residue = mpmath.mpf(0)
        for k in (mpmath.mpf("0.5"), mpmath.mpf(1), mpmath.mpf(2)):
            th = b * k
            sig = _exact_sigma_plus(zeta, c0, d_c * (1 + nu), th)
            lam = (sig - 1j * c0 * th) / s
            err = max(err, abs(lam.imag + k**3) / k**3, abs(lam.real + eps * k**2 * (1 + k**2)) / (eps * k**2 * (1 + k**2)))
            residue = max(residue, abs(zeta / (2 * sig + zeta) - 1))
        return err, residue

    e1, r1 = worst(mpmath.mpf(10) ** -8)
    e2, _ = worst(mpmath.mpf(10) ** -8 / 4)
    _record(out, "eq. (4): scaled exact sigma_+ vs -i k^3 - eps k^2 (1 + k^2) at mu = -1e-8", e1, 1e-4,
            "exact eq. (sigmapm) in mpmath at theta = b k, k = 1/2, 1, 2; relative error of real and imaginary parts")
    _record(out, "eq. (4): the error is O(mu) (order from mu = -1e-8 and -2.5e-9; expect 1)", abs(mpmath.log(e1 / e2, 4) - 1), 0.1,
            "ratio of the relative errors at two mu")
    _record(out, "eq. (4): slow-branch residue 1/(sigma_+ - sigma_-) vs 1/zeta (noise factor) at mu = -1e-8", r1, 1e-2,
            "zeta/(2 sigma_+ + zeta) - 1 at theta = b k: the noise enters the slow mode as f/zeta to O(sqrt(-mu))")
