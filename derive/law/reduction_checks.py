"""Independent checks of a law's reduction (:func:`verify_reduction`): other methods than the derivation's.

The derivation (:mod:`derive.law.reduction`) expands the steady lattice equation symbolically in F's partial
derivatives and assembles the solvability from a generic moment table. Here instead:

* V_e and its derivatives: mpmath.diff of the bracketed root of F(h, 0, v, h) = 0 (no sympy derivative);
* the dispersion: mpmath.taylor of the closed-form root of the ring's quadratic sigma^2 - b sigma - cc = 0, with
  F's first partials by mpmath.diff;
* the kink-antikink (mKdV) and the soliton (KdV): the *exact* steady lattice residual
  E(xi) = F(h + r(xi), c r'(xi), V + W(xi), h + r(xi - 1)) - c W'(xi), W = c B(d) r (Bernoulli series to
  B_ORDER, exact to far beyond the terms kept), evaluated on the leading-order profile at eps and eps/2 (Richardson
  removes O(eps^2)), gives the O(eps) correction M as numbers; its solvability integrals against the adjoint zero
  mode are done by mpmath.quad. If K, A, BETA (or the KdV coefficients) were wrong the leading order would not
  vanish on the profile and these checks fail.
"""

from __future__ import annotations

from functools import cache

import mpmath
import sympy as sp

from ..core.checks import record, rel
from . import kdv
from .reduction import QUADRATIC_RTOL

#: Bernoulli series order of W = c B(d) r in the exact residual (d ~ eps: truncation ~ eps^(B_ORDER + 1)).
B_ORDER = 8
#: The small parameter of the residual checks, and the extra digits they run at (E ~ eps^4 of F's scale).
EPS = mpmath.mpf("1e-8")
EXTRA_DPS = 45
#: The quadratures' digits: the extrapolated M is good to ~eps^2 = 1e-16 (smooth in z, so tanh-sinh converges).
QUAD_DPS = 20


@cache
def _tanh_derivatives(n: int, kind: str) -> tuple:
    """Polynomials p_k(T) with d^k/dy^k f(y) = p_k(tanh y), f = tanh (kind "tanh") or sech^2 ("sech2"), k <= n."""
    T = sp.Symbol("T")
    p = T if kind == "tanh" else 1 - T**2
    out = [p]
    for _ in range(n):
        p = sp.expand(sp.diff(p, T) * (1 - T**2))
        out.append(p)
    return tuple(sp.lambdify(T, q, "mpmath") for q in out)


def _residual(f, h0, base, c, cv, derivatives, shifted):
    """E at one xi: derivatives = [r, r', ..., r^(B_ORDER + 1)] there, shifted = r(xi - 1)."""
    bern = [mpmath.bernoulli(n) if n != 1 else mpmath.mpf(-1) / 2 for n in range(B_ORDER + 1)]
    w = c * mpmath.fsum(bern[n] / mpmath.factorial(n) * derivatives[n] for n in range(B_ORDER + 1))
    acc = c**2 * mpmath.fsum(bern[n] / mpmath.factorial(n) * derivatives[n + 1] for n in range(B_ORDER + 1))
    return mpmath.re(f(h0 + derivatives[0], c * derivatives[1], base + w, h0 + shifted, cv)) - acc


def _speed_and_slope(f, h0, v0, cv):
    """c0 = -(F_h + F_hb)/F_v and F_v at the uniform flow, by mpmath.diff."""
    fh = mpmath.diff(lambda x: f(x, 0, v0, h0, cv), h0)
    fv = mpmath.diff(lambda x: f(h0, 0, x, h0, cv), v0)
    fhb = mpmath.diff(lambda x: f(h0, 0, v0, x, cv), h0)
    return -(fh + fhb) / fv, fv


def _ve_derivatives(F, params, control, h_c, orders=(1, 2, 3, 4)) -> dict[int, mpmath.mpf]:
    def ve(x):
        return kdv.equilibrium_speed(F, params, x, control=control, dps=mpmath.mp.dps)

    return {n: mpmath.diff(ve, mpmath.mpf(h_c), n) for n in orders}


def _dispersion_taylor(f, h0, v0, cv, order: int = 4) -> list:
    """Taylor coefficients in theta of the ring's slow root, closed form (quadratic formula), by mpmath.taylor."""
    grads = [mpmath.diff(lambda x, i=i: f(*[x if j == i else (h0, 0, v0, h0)[j] for j in range(4)], cv),
                         (h0, 0, v0, h0)[i]) for i in range(4)]
    fh, fdv, fv, fhb = grads

    def sigma(theta):
        e = mpmath.exp(1j * theta)
        b = fdv * (e - 1) + fv
        cc = (e - 1) * (fh + fhb / e)
        disc = mpmath.sqrt(b**2 + 4 * cc)
        # the root that vanishes at theta = 0 (b(0) = F_v < 0): (b + sqrt(b^2 + 4 cc))/2 with sqrt -> -b
        return (b + disc) / 2 if mpmath.re(disc / b) < 0 else (b - disc) / 2

    return mpmath.taylor(sigma, mpmath.mpf(0), order)


def verify_reduction(F: sp.Expr, params: dict, h_c, v_c, red, *, control: sp.Symbol | None = None,
                     dps: int = 30) -> dict[str, dict]:
    """Independent checks of ``red`` (a :class:`derive.law.reduction.Reduction` of F at (h_c, v_c)), as a
    VERIFICATION record: {check: {residual, tolerance, method, backs}} (:func:`derive.core.checks.record`)."""
    control = kdv._control(params, control, "verify_reduction")
    out: dict[str, dict] = {}
    f, _, _ = kdv._first_order(F, kdv._fixed(params, control), control)
    with mpmath.workdps(dps + 10):
        h0, v0, cv = mpmath.mpf(h_c), mpmath.mpf(v_c), mpmath.mpf(params[control])
        ve = _ve_derivatives(F, params, control, h0)
        taylor = _dispersion_taylor(f, h0, v0, cv)
    method = "mpmath.diff of the bracketed root of F(h, 0, v, h) = 0"
    # V_e'' against the natural size of a second derivative, sqrt(|V_e' V_e'''|): the reduction's decision
    yardstick = mpmath.sqrt(abs(ve[1] * ve[3]))
    for j in range(1, 5):
        record(out, f"dispersion k{j}: mpmath.taylor of the ring root", abs(red.dispersion[j] - taylor[j]), 1e-15,
               "closed-form root of sigma^2 - b sigma - cc = 0, F's slopes by mpmath.diff", backs=("DISPERSION",))
    out.update(_side_check(f, F, params, control, h0, red.side, dps))
    if red.kind == "mKdV":
        cs = red.constants
        record(out, "C0: V_e'(h_c)", rel(cs["C0"], ve[1]), 1e-15, method)
        record(out, "UV3: V_e'''(h_c)", rel(cs["UV3"], ve[3]), 1e-12, method)
        record(out, "UV4: V_e''''(h_c)", abs(cs["UV4"] - ve[4]) / max(abs(ve[3]), abs(ve[4])), 1e-10, method)
        record(out, "REDUCTION: V_e''(h_c) = 0 (mKdV)", abs(ve[2]) / yardstick, QUADRATIC_RTOL, method,
               backs=("REDUCTION",))
        out.update(_kink_checks(f, F, params, control, h0, cs, dps, red.side))
    else:
        k = red.kdv
        record(out, "REDUCTION: V_e''(h_c) != 0 (KdV)", QUADRATIC_RTOL * yardstick / abs(ve[2]), 1, method,
               backs=("REDUCTION",))
        record(out, "KDV speed: V_e'(h_c)", rel(k["speed"], ve[1]), 1e-15, method, backs=("KDV",))
        record(out, "KDV quadratic: V_e''(h_c)/2", rel(k["quadratic"], ve[2] / 2), 1e-12, method, backs=("KDV",))
        record(out, "KDV dispersive: -i k3 of the ring root", rel(k["dispersive"], mpmath.re(1j * taylor[3])), 1e-15,
               "mpmath.taylor of the closed-form ring root (sigma = i c0 theta - i D theta^3 + ...)", backs=("KDV",))
        if "width" in k:
            out.update(_soliton_checks(f, F, params, control, h0, k, dps))
    return out


def _richardson(value_at):
    """2 g(eps/2) - g(eps): the O(eps) term of g(eps) = g0 + eps g1 + ... cancelled."""
    return 2 * value_at(EPS / 2) - value_at(EPS)


def _side_check(f, F, params, control, h0, side: int, dps) -> dict:
    """The side the constants hold on is the unstable one: the ring's long waves (Re of the theta^2 coefficient of
    the exact slow root) grow at control_c (1 - side eps^2) and decay at control_c (1 + side eps^2), eps = 1e-3."""
    out: dict[str, dict] = {}
    with mpmath.workdps(dps + EXTRA_DPS):
        cv_c = mpmath.mpf(params[control])
        growth = {}
        for s in (side, -side):
            cv = cv_c * (1 - s * mpmath.mpf("1e-6"))
            base = kdv.equilibrium_speed(F, {**params, control: cv}, h0, control=control, dps=mpmath.mp.dps)
            growth[s] = mpmath.re(_dispersion_taylor(f, h0, base, cv)[2])
    ok = growth[side] > 0 > growth[-side]
    record(out, "CONTROL_SIDE: long waves grow at control_c (1 - side eps^2), decay across", 0 if ok else 1, 0,
           f"Re theta^2 coefficient of the exact ring root at eps = 1e-3: {mpmath.nstr(growth[side], 3)} on the side, "
           f"{mpmath.nstr(growth[-side], 3)} across")
    return out


def _kink_checks(f, F, params, control, h0, cs, dps, side: int) -> dict:
    """gamma_pm, gamma*, alpha and I_n by quadrature of the exact lattice residual on the kinks, at control =
    control_c (1 - side eps^2)."""
    out: dict[str, dict] = {}
    k, amp = cs["K"], mpmath.sqrt(cs["AMPLITUDE_FACTOR"])
    tanh_d = _tanh_derivatives(B_ORDER + 1, "tanh")
    with mpmath.workdps(dps + EXTRA_DPS):
        cv_c = mpmath.mpf(params[control])

        def state(eps):
            cv = cv_c * (1 - side * eps**2)
            at = {**params, control: cv}
            base = kdv.equilibrium_speed(F, at, h0, control=control, dps=mpmath.mp.dps)
            c0, fv = _speed_and_slope(f, h0, base, cv)
            return cv, base, c0, fv

        states = {e: state(e) for e in (EPS, EPS / 2)}

    def correction(z, theta, gamma):
        """M[R0](z) at one gamma: -(E / norm) / eps, Richardson-extrapolated."""
        with mpmath.workdps(dps + EXTRA_DPS):
            def at(eps):
                cv, base, c0, fv = states[eps]
                c = c0 * (1 - eps**2 * gamma)
                scale, dz = eps * amp * mpmath.sqrt(gamma), eps * k * mpmath.sqrt(gamma)
                T = mpmath.tanh(theta * z)
                ders = [scale * (dz * theta) ** n * tanh_d[n](T) for n in range(B_ORDER + 2)]
                shifted = scale * mpmath.tanh(theta * (z - dz))
                e = _residual(f, h0, base, c, cv, ders, shifted)
                return -e / (-fv * c0 * amp * eps**3 * gamma ** mpmath.mpf(1.5)) / eps

            return _richardson(at)

    with mpmath.workdps(QUAD_DPS):
        sides = []
        for theta in (cs["THETA_PLUS"], cs["THETA_MINUS"]):
            p = 1 / theta**2

            def phi0(z, theta=theta, p=p):
                return mpmath.sech(theta * z) ** p

            n = mpmath.quad(phi0, [-mpmath.inf, 0, mpmath.inf])
            j = [mpmath.quad(lambda z, g=g, theta=theta: phi0(z) * correction(z, theta, g), [-mpmath.inf, 0, mpmath.inf])
                 / mpmath.sqrt(g) for g in (mpmath.mpf(1) / 2, mpmath.mpf(1))]
            # j(g) = A + B/g at g = 1/2 and 1
            b = j[0] - j[1]
            a = j[1] - b
            sides.append((a, b, n, p))
        (ap, bp, np_, pp), (am, bm, nm, pm) = sides
        gamma_star = (np_ * bm - nm * bp) / (nm * ap - np_ * am)
        alpha = 2 * (bp / np_ - bm / nm)
        method = ("solvability integrals (Phi0, M[R0]) by mpmath.quad, M from the exact lattice residual on "
                  "tanh(theta z) at eps = 1e-8 and 5e-9 (Richardson)")
        record(out, "GAMMA_PLUS: quadrature of the exact lattice residual", rel(cs["GAMMA_PLUS"], -bp / ap), 1e-9, method)
        record(out, "GAMMA_MINUS: quadrature of the exact lattice residual", rel(cs["GAMMA_MINUS"], -bm / am), 1e-9, method)
        record(out, "GAMMA_STAR: quadrature of the exact lattice residual", rel(cs["GAMMA_STAR"], gamma_star), 1e-9, method,
               backs=("GAMMA_STAR", "AMPLITUDE", "BETA", "K", "AMPLITUDE_FACTOR"))
        record(out, "ALPHA: quadrature of the exact lattice residual", rel(cs["ALPHA"], alpha), 1e-9, method,
               backs=("ALPHA", "RELAX_C"))
        for side, p in (("PLUS", pp), ("MINUS", pm)):
            for m in range(3):
                integral = mpmath.quad(lambda x, p=p, m=m: mpmath.sech(x) ** (p + 2 * m), [-mpmath.inf, 0, mpmath.inf])
                record(out, f"I{m}_{side}: quadrature of sech^(1/theta^2 + 2n)", rel(cs[f"I{m}_{side}"], integral),
                       1e-18, "mpmath.quad of eq. (alpha)'s integral")
    return out


def _soliton_checks(f, F, params, control, h0, k, dps) -> dict:
    """The soliton's width by the solvability of the exact lattice residual's O(eps) part (quadrature)."""
    out: dict[str, dict] = {}
    D, Q, side = k["dispersive"], k["quadratic"], k["control_side"]
    sech2_d = _tanh_derivatives(B_ORDER + 1, "sech2")
    with mpmath.workdps(dps + EXTRA_DPS):
        cv_n = mpmath.mpf(params[control])
        v_n = kdv.equilibrium_speed(F, params, h0, control=control, dps=mpmath.mp.dps)
        c0_n, _ = _speed_and_slope(f, h0, v_n, cv_n)

        def state(eps):
            cv = cv_n * (1 - side * eps**2)
            at = {**params, control: cv}
            base = kdv.equilibrium_speed(F, at, h0, control=control, dps=mpmath.mp.dps)
            _, fv = _speed_and_slope(f, h0, base, cv)
            return cv, base, fv

        states = {e: state(e) for e in (EPS, EPS / 2)}

    def correction(X, b):
        with mpmath.workdps(dps + EXTRA_DPS):
            a = 6 * D * b**2 / Q
            shift = 4 * D * b**2 + side * k["speed_of_control"]

            def at(eps):
                cv, base, fv = states[eps]
                c = c0_n + eps**2 * shift
                T = mpmath.tanh(b * X)
                ders = [eps**2 * a * (eps * b) ** n * sech2_d[n](T) for n in range(B_ORDER + 2)]
                shifted = eps**2 * a * mpmath.sech(b * (X - eps)) ** 2
                return _residual(f, h0, base, c, cv, ders, shifted) / (-fv * eps**5)

            return _richardson(at), a

    with mpmath.workdps(QUAD_DPS):
        b_rep = 1 / k["width"]
        js = []
        for b in (b_rep / 2, b_rep):
            def integrand(X, b=b):
                m5, a = correction(X, b)
                return -2 * a * b * mpmath.sech(b * X) ** 2 * mpmath.tanh(b * X) * m5  # u0' M5
            a = 6 * D * b**2 / Q
            js.append(mpmath.quad(integrand, [-mpmath.inf, 0, mpmath.inf]) / (a**2 * b))
        # j(b) = alpha + beta b^2 (a ~ b^2, dc ~ b^2): its root is the selected b
        slope = (js[1] - js[0]) / (b_rep**2 - b_rep**2 / 4)
        b2 = b_rep**2 - js[1] / slope
        record(out, "KDV width: solvability of the exact lattice residual", rel(k["width"], 1 / mpmath.sqrt(b2)), 1e-9,
               "int u0' M5 = 0 with M5 from the exact lattice residual on a sech^2(b X) at eps = 1e-8 and 5e-9 "
               "(Richardson), mpmath.quad at two b, root of the linear law in b^2", backs=("KDV",))
    return out
