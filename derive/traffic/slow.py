"""Slow dynamics of one kink-antikink pair on a finite ring: d gamma / d tau and its decay rate.

Notation of :mod:`derive.traffic.kink`: R(z) with z = eps sqrt(6 gamma) (n + c0 t - eps^2 c0 int gamma dt)
and r = eps A0 sqrt(gamma) R, A0^2 = 6 c0/|(UV)'''| (eq. scaling). The derivation, in steps that
each function below carries out or checks (docs/slow_dynamics.md):

1. Time scale. With gamma = gamma(t), d/dt at fixed n of r gives, besides the steady terms,
   eps A0 sqrt(gamma) (gamma_t / 2 gamma) d_z(z R) (:func:`gamma_dot_terms`). The O(eps^4) terms
   of eq. (lattice) are eps A0 sqrt(gamma) * eps^3 c0 gamma sqrt(6 gamma) d_z[R'' + R - R^3 + ...]
   (:func:`time_normalisation`: frame shift and the exact k_3 = -i c0/6 balance when
   k^2 = 6 gamma). So in T = eps^3 c0 sqrt(6) gamma^(3/2) t the evolution equation is

       d_T R + (gamma_T / 2 gamma) d_z(z R) = d_z { R'' + R - R^3 + beta (R^2)' - eps M[R] },

   and the gamma-dot term is O(eps) (part of eps M) when gamma_T = O(eps): gamma evolves on
   tau = sqrt(6) c0 eps^4 t, on which eq. (M)'s term zR/(2 gamma^(5/2)) d gamma/d tau is exactly
   right (docs/paper_notes.md, item 4; neither eps t nor eps^3 t).
2. Projection. The ring's adjoint null vector is Psi0 of eq. (psi0) (periodic, -1 outside and
   +1 between the kinks, Psi0' = alpha+ Phi0+ + alpha- Phi0-). Projecting removes every O(1)
   term and every O(eps) response R1, leaving

       (gamma_T / 2 gamma) <Psi0, d_z(z R0)> = eps <Psi0', M[R0]> = eps sum_k alpha_k (Phi0_k, M[R0]).

   Inertia: with z R0 taken about each kink's centre (the separation is fixed by the mean
   headway), <Psi0, d_z(zR0)> = L - sum_k J(1/theta_k^2)/|theta_k|, J(p) = 2/p, so
   = L - 2 (theta+ - theta-) (:func:`kink_extent`; the paper's "L - (theta+ - theta-)" with its
   L the half ring of eq. b-eff). Force: alpha_k (Phi0_k, M) = 2 sgn(theta_k) sqrt(gamma)
   (A_k + B_k/gamma)/n_k with the integrals of :func:`derive.traffic.kink.solvability`; their sum is
   exactly alpha sqrt(gamma) (1/gamma - 1/gamma*) (:func:`ring_force`), alpha = (w+ + w-)/eta.
3. Hence, L = eps sqrt(6 gamma) N the ring length in z,

       (L - 2 (theta+ - theta-)) d gamma / d tau = 2 alpha gamma^2 (1 - gamma/gamma*),

   eq. (f-hatten) with a factor 2 and the full ring. Linearised at gamma*, in the units of
   eq. (rOV2):

       rate(eps, N) = C eps^3 / (N - W / eps),   C = 2 c0 alpha sqrt(gamma*) = 2 sqrt(6 gamma*) D_h (w+ + w-),
                                                 W = 2 (theta+ - theta-) / sqrt(6 gamma*).

4. Mechanism, checked independently (:func:`transport_rate`): relative to the kinks, small
   plateau deviations are carried downstream at the kinematic-wave speed (UV)'(h) minus the
   jam speed (chord slope of UV), 2 c0 gamma eps^2 cars per unit time (2 in z per T,
   :func:`plateau_transport_speed`). Each kink takes the deviation arriving from behind and
   emits the one its own existence condition K1 n_k + (Phi0_k, M) = 0 allows on the plateau
   ahead; the two existence curves cross at gamma* with different slopes, so one round trip
   multiplies a deviation by mu, ln mu = 2 sqrt(gamma*) eps (A+/n+ - A-/n-) = -eps alpha/sqrt(gamma*),
   in the round-trip time L/2. Same C.

The constants a model needs are C0, ALPHA, GAMMA_STAR, THETA_PLUS, THETA_MINUS (HIROTA for the
second form of C); :func:`slow_constants` gives RELAX_C and RELAX_WIDTH, which the generated
module's ``relaxation_rate(eps, n_cars)`` uses.
"""

from __future__ import annotations

from collections.abc import Mapping

import mpmath
import sympy as sp

from ..core import linear
from ..core.identity import combine, rational_residual
from . import kink

eps, t, n = sp.symbols("epsilon t n", positive=True)
tau_sym = sp.Symbol("tau", positive=True)
L_ring = sp.Symbol("L", positive=True)  # ring length in z
g = sp.Symbol("gamma", positive=True)
g_star = sp.Symbol("gamma_star", positive=True)
p_sym = sp.Symbol("p", positive=True)  # p = 1/theta^2 of one kink
x = sp.Symbol("x", real=True)


def gamma_dot_terms() -> dict[str, sp.Expr]:
    """d r/dt at fixed n for r = eps A0 sqrt(gamma(t)) R(z, t), z = eps sqrt(6 gamma(t)) X(t).

    X = n + c0 t - eps^2 c0 Phi(t), Phi' = gamma (the phase of the velocity shift, eq. scaling
    with gamma t replaced by its integral so that no secular t R term appears). Returns the
    parts of dr/dt: 'frame' (proportional to dR/dz from dX/dt), 'gamma_dot' (the rest
    proportional to gamma'), and 'residual' = gamma_dot - eps A0 sqrt(gamma) gamma'/(2 gamma) d_z(z R),
    which is 0.
    """
    A0, c0 = sp.symbols("A0 c0", positive=True)
    G = sp.Function("gamma", positive=True)(t)
    Phi = sp.Function("Phi")(t)
    zz = sp.Symbol("z", real=True)
    R = sp.Function("R")
    X = n + c0 * t - eps**2 * c0 * Phi
    z_of_t = eps * sp.sqrt(6 * G) * X
    r = eps * A0 * sp.sqrt(G) * R(z_of_t, t)
    drdt = sp.diff(r, t).subs(sp.Derivative(Phi, t), G)
    # express through z: X = z / (eps sqrt(6 gamma))
    drdt = drdt.subs(X, zz / (eps * sp.sqrt(6 * G))).doit()
    drdt = drdt.subs(z_of_t, zz)
    gd = sp.Derivative(G, t)
    gamma_part = sp.expand(drdt).coeff(gd) * gd
    expected = eps * A0 * sp.sqrt(G) * gd / (2 * G) * sp.diff(zz * R(zz, t), zz)
    return {"gamma_dot": gamma_part, "residual": rational_residual((gamma_part - expected).doit())}


def time_normalisation(dispersion: list[sp.Expr] | None = None) -> dict[str, sp.Expr]:
    """The unit of T from the linear operator: frame shift against the exact k_3.

    In the frame X = n + c0 (1 - eps^2 gamma) t, d_t r = sigma_+(d_X) r + N/a leaves, on r =
    eps A0 sqrt(gamma) R(z), z = eps k X, the O(eps^4) linear terms eps^3 c0 gamma k R' (frame)
    and i k_3 (eps k)^3 R''' with k_3 the exact theta^3 coefficient of sigma_+ at a = a_n (= -i c0/6,
    :func:`derive.core.linear.dispersion_coefficients`; a - a_c = O(eps^2) changes it at O(eps^2)). They are
    equal (so that they combine into d_z(R + R'')) iff k^2 = 6 gamma, and then both are eps^3 c0 gamma sqrt(6 gamma) R': the unit
    of T. Returns k^2, the unit, and tau/t = eps T_unit / gamma^(3/2). ``dispersion``: the k_j if already
    computed (:func:`derive.core.linear.dispersion_coefficients`).
    """
    k3 = (dispersion or linear.dispersion_coefficients())[3]
    k3_real = sp.cancel(k3 / (-sp.I))  # d_X^3 coefficient: (i q)^3 = -i q^3
    k = sp.Symbol("k", positive=True)
    frame = eps**3 * linear.c0 * g * k
    dispersion = k3_real.subs(linear.a, linear.neutral_curve()) * (eps * k) ** 3  # at a = a_c (leading order)
    # frame ~ k, dispersion ~ k^3: their nonzero balance fixes k^2
    if sp.degree(frame, k) != 1 or sp.degree(dispersion, k) != 3:
        raise AssertionError("the frame term must be linear and the dispersive one cubic in k")
    k_sq = sp.cancel((frame / k) / (dispersion / k**3))
    unit = sp.factor(frame.subs(k, sp.sqrt(k_sq)))
    return {"k_squared": sp.cancel(k_sq), "T_per_t": unit, "tau_per_t": sp.factor(eps * unit / g ** sp.Rational(3, 2))}


def plateau_transport_speed(unit: sp.Expr | None = None) -> dict[str, sp.Expr]:
    """Speed of a small plateau deviation relative to the kinks, two ways (must agree).

    Scaled: d_T u = d_z[(1 - 3 R^2) u] at R = +-1, i.e. u moves at +2 in z per T. Physical:
    kinematic wave (UV)'(h_c + b) minus the jam speed Delta(UV)/Delta h between h_c +- b, with
    (UV) = UV0 + c0 r + UV3 r^3/6 (UV'' = 0 at h_c), b = eps A0 sqrt(gamma): in cars per unit time
    it is 2 c0 gamma eps^2, which is 2 in z per T. ``unit``: T per t if already computed (:func:`time_normalisation`).
    """
    b, uv3 = sp.symbols("b UV3", real=True)
    c0 = linear.c0

    def flux(r):
        return c0 * r + uv3 * r**3 / 6

    chord = sp.cancel((flux(b) - flux(-b)) / (2 * b))
    kinematic = sp.diff(flux(b), b)
    relative = sp.expand(chord - kinematic)  # > 0: downstream (toward n + 1) relative to the jam
    abs3 = sp.Symbol("abs3", positive=True)  # |(UV)'''|, UV3 = -abs3 at the critical point
    relative = relative.subs(uv3, -abs3).subs(b, eps * sp.sqrt(6 * c0 * g / abs3))
    unit = unit if unit is not None else time_normalisation()["T_per_t"]
    z_per_n = eps * sp.sqrt(6 * g)
    scaled = combine(relative * z_per_n / unit)
    return {"cars_per_time": sp.expand(relative), "z_per_T": scaled, "scaled_equation": sp.Integer(2)}


def kink_extent() -> dict[str, sp.Expr]:
    """<Psi0, d_z (z R0)> = L - sum_k J(p_k)/|theta_k|, J(p) = 2/p: the finite extent of the kinks.

    Per kink, in x = |theta| (z - z_k): J(p) = int [1 - Psi (x tanh x)'] dx with
    Psi = (1/I0) int_{-x}^{x} sech^p. Integrating by parts (boundary terms vanish because
    1 - Psi tanh x decays), J = int Psi' x tanh x dx, and x tanh x sech^p = -(x/p) (sech^p)',
    so J = (2/I0)(I0/p) = 2/p. Returned: the two integrand identities (must be 0) and the
    total extent 2 (theta+ - theta-) = 2 sqrt(beta^2 + 2).
    """
    Psi = sp.Function("Psi")
    by_parts = sp.diff(x - Psi(x) * x * sp.tanh(x), x) - (1 - Psi(x) * sp.diff(x * sp.tanh(x), x)) \
        + sp.Derivative(Psi(x), x) * x * sp.tanh(x)
    sech_identity = x * sp.tanh(x) * sp.sech(x) ** p_sym + x / p_sym * sp.diff(sp.sech(x) ** p_sym, x)
    per_kink = (2 / p_sym).subs(p_sym, 1 / kink.theta_p**2) / kink.theta_p \
        + (2 / p_sym).subs(p_sym, 1 / kink.theta_m**2) / sp.Abs(kink.theta_m)
    total = sp.expand(per_kink)
    return {"by_parts": rational_residual(by_parts.doit()), "sech_identity": rational_residual(sech_identity),
            "extent": total, "extent_vs_beta": kink.rationalise(total - 2 * sp.sqrt(kink.beta**2 + 2))}


def extent_quadrature(theta: mpmath.mpf) -> mpmath.mpf:
    """J(1/theta^2)/|theta| by mpmath quadrature (independent check of 2 |theta|), at the caller's precision.

    J = 2 int_0^inf [1 - Psi(y) (y tanh y)'] dy with Psi(y) = (1/I0) int_{-y}^{y} sech^p, the regularised
    incomplete beta function I_{tanh^2 y}(1/2, p/2) = 1 - I_{sech^2 y}(p/2, 1/2); each is evaluated by the
    hypergeometric series of whichever argument is below 1/2 (I_x(a, b) = x^a 2F1(a, 1 - b; a + 1; x) / (a B(a, b))),
    with B(p/2, 1/2) computed once, and the outer integral by tanh-sinh over [0, inf) (the integrand is analytic and
    decays like exp(-min(p, 2) y))."""
    p = 1 / theta**2
    a, half = p / 2, mpmath.mpf(1) / 2
    norm = mpmath.beta(a, half)

    def psi(y):
        w = mpmath.sech(y) ** 2
        if w < half:
            return 1 - w**a * mpmath.hyp2f1(a, half, a + 1, w) / (a * norm)
        s = 1 - w
        return s**half * mpmath.hyp2f1(half, 1 - a, half + 1, s) / (half * norm)

    def integrand(y):
        return 1 - psi(y) * (mpmath.tanh(y) + y * mpmath.sech(y) ** 2)

    return 2 * mpmath.quad(integrand, [0, mpmath.inf]) / abs(theta)


def ring_force(plus: kink.Solvability, minus: kink.Solvability, gamma_star: sp.Expr) -> dict[str, sp.Expr]:
    """sum_k alpha_k (Phi0_k, M[R0]) / sqrt(gamma) from the kink integrals, and its closed form.

    alpha_k = 2 theta_k / I0_k (eq. alpha) and (Phi0_k, M) = (I1_k/|theta_k|) sqrt(gamma) (A_k + B_k/gamma),
    so alpha_k (Phi0_k, M) = 2 sgn(theta_k) sqrt(gamma) (A_k + B_k/gamma)/n_k. The claim:
    the sum is alpha (1/gamma - 1/gamma*), alpha = (w+ + w-)/eta.
    """
    force = 2 * ((plus.part0 + plus.part1 / g) / plus.norm - (minus.part0 + minus.part1 / g) / minus.norm)
    alpha = kink.relaxation_prefactor(kink.theta_p, kink.theta_m)
    claim = alpha * (1 / g - 1 / gamma_star)
    return {"force": force, "closed_form": claim, "residual": rational_residual(force - claim)}


def gamma_equation(gamma_star: sp.Expr = g_star) -> dict[str, sp.Expr]:
    """d gamma/d tau on the ring (tau = sqrt6 c0 eps^4 t), its fixed point and linear rate.

    From the projection: (gamma_T / 2 gamma)(L - E) = eps sqrt(gamma) alpha (1/gamma - 1/gamma*),
    E = 2 (theta+ - theta-), and d gamma/d tau = gamma^(3/2) gamma_T / eps.
    """
    alpha = kink.relaxation_prefactor(kink.theta_p, kink.theta_m)
    extent = 2 * (kink.theta_p - kink.theta_m)
    gamma_T = 2 * g * eps * sp.sqrt(g) * alpha * (1 / g - 1 / gamma_star) / (L_ring - extent)
    rhs = sp.factor(g ** sp.Rational(3, 2) * gamma_T / eps)
    fixed = sorted(sp.roots(sp.Poly(sp.numer(sp.together(rhs)), g)), key=sp.default_sort_key)
    rate_tau = sp.factor(-sp.diff(rhs, g).subs(g, gamma_star))
    return {"d_gamma_d_tau": rhs, "fixed_points": fixed, "rate_tau": rate_tau, "extent": extent,
            "paper_form_residual": rational_residual(rhs * (L_ring - extent) - 2 * alpha * g**2 * (1 - g / gamma_star))}


def rate_in_t(gamma_star: sp.Expr = g_star) -> sp.Expr:
    """The decay rate in the time of eq. (rOV2), N cars: rate_tau * tau/t with L = eps sqrt(6 gamma*) N."""
    n_cars = sp.Symbol("N", positive=True)
    rate_tau = gamma_equation(gamma_star)["rate_tau"]
    tau_per_t = time_normalisation()["tau_per_t"]
    return sp.factor((rate_tau * tau_per_t).subs(L_ring, eps * sp.sqrt(6 * gamma_star) * n_cars))


def transport_rate(plus: kink.Solvability, minus: kink.Solvability, gamma_star: sp.Expr) -> dict[str, sp.Expr]:
    """The same rate from the kink maps (step 4 of the module docstring), leading order in 1/L.

    A kink of given gamma has, on both plateaus R = +-1 + eps delta, delta = (sqrt(gamma)/2)
    (rho41 + (A + B/gamma)/n) (plateau of the once-integrated eq. steady with K1 from the
    solvability). Physical plateaus r = eps A0 (+-sqrt(gamma) + eps s(gamma)), s = gamma delta/sqrt(gamma).
    The + kink maps the jam deviation (behind it) to the free one (ahead), the - kink the
    free one to the jam one; ln of the product of the two slopes, to O(eps), is
    ln mu = 4 sqrt(gamma) eps (s+' - s-'), and the round trip at speed 2 takes L/2. 'residual' is the
    difference of the two rates at gamma*, 'normalised_residual' the same times sqrt(gamma*) L / eps (a rational
    function of the kink constants: 0 exactly when 'residual' is).
    """
    def s_of(side):
        return g * (kink.rho41 + (side.part0 + side.part1 / g) / side.norm) / 2

    ln_mu = 4 * sp.sqrt(g) * eps * (sp.diff(s_of(plus), g) - sp.diff(s_of(minus), g))
    alpha = kink.relaxation_prefactor(kink.theta_p, kink.theta_m)
    rate_T = -ln_mu / (L_ring / 2)
    adiabatic_T = 2 * eps * alpha / (sp.sqrt(g) * L_ring)  # gamma_equation at L >> extent, in T units
    # times sqrt(gamma) L / eps (not 0) the difference is rational in gamma, so it stays decidable at gamma = gamma*
    normalised = combine((rate_T - adiabatic_T) * sp.sqrt(g) * L_ring / eps).xreplace({g: gamma_star})
    return {"ln_mu": ln_mu, "rate_T": rate_T, "residual": (rate_T - adiabatic_T).subs(g, gamma_star),
            "normalised_residual": normalised}


def relax_formulas(c0, alpha, gamma_star, theta_plus, theta_minus) -> dict[str, sp.Expr]:
    """RELAX_C = 2 c0 alpha sqrt(gamma*) and RELAX_WIDTH = 2 (theta+ - theta-)/sqrt(6 gamma*) as expressions."""
    return {"RELAX_C": 2 * c0 * alpha * sp.sqrt(gamma_star),
            "RELAX_WIDTH": 2 * (theta_plus - theta_minus) / sp.sqrt(6 * gamma_star)}


def slow_constants(values: Mapping[str, object]) -> dict[str, mpmath.mpf]:
    """RELAX_C and RELAX_WIDTH (rate = C eps^3 / (N - W/eps)) from a model's constants (mpmath).

    Needs C0, ALPHA, GAMMA_STAR, THETA_PLUS, THETA_MINUS (the names of generated/NAME.py); also
    returns C by its second form 2 sqrt(6 gamma*) D_h (w+ + w-) when HIROTA is given.
    """
    c0, alpha, gs = (mpmath.mpf(values[k]) for k in ("C0", "ALPHA", "GAMMA_STAR"))
    tp, tm = mpmath.mpf(values["THETA_PLUS"]), mpmath.mpf(values["THETA_MINUS"])
    out = {"RELAX_C": 2 * c0 * alpha * mpmath.sqrt(gs),
           "RELAX_WIDTH": 2 * (tp - tm) / mpmath.sqrt(6 * gs)}
    if "HIROTA" in values:
        w = abs(tp) / (1 + tp**2) + abs(tm) / (1 + tm**2)
        out["RELAX_C_HIROTA_FORM"] = 2 * mpmath.sqrt(6 * gs) * mpmath.mpf(values["HIROTA"]) * w
    return out


def relaxation_rate(values: Mapping[str, object], eps_value: float, n_cars: float) -> float:
    """rate(eps, N) = C eps^3 / (N - W/eps) (1/time, eq. rOV2 units), a = a_c (1 - eps^2), h = h_c."""
    k = slow_constants(values)
    return float(k["RELAX_C"] * mpmath.mpf(eps_value) ** 3 / (n_cars - k["RELAX_WIDTH"] / mpmath.mpf(eps_value)))


def generic_checks(plus: kink.Solvability | None = None, minus: kink.Solvability | None = None,
                   gstar: sp.Expr | None = None, dispersion: list[sp.Expr] | None = None) -> dict[str, sp.Expr]:
    """Every symbolic identity of the derivation (each must be 0), decided exactly (:mod:`derive.core.identity`).

    The kink integrals and gamma* default to a fresh :func:`derive.traffic.kink.solvability`; pass those
    of ``derive.traffic.derivation.generic_traffic()`` (plus, minus, gamma_star) to reuse its cache, and its
    dispersion coefficients to skip recomputing them.
    """
    plus = plus or kink.solvability(kink.theta_p)
    minus = minus or kink.solvability(kink.theta_m)
    gstar = gstar if gstar is not None else kink.selected_gamma(plus, minus)
    out = {"gamma-dot terms = eps A0 sqrt(gamma) gamma'/(2 gamma) d_z(zR)": gamma_dot_terms()["residual"]}
    tn = time_normalisation(dispersion)
    out["k^2 = 6 gamma"] = rational_residual(tn["k_squared"] - 6 * g)
    out["tau = sqrt6 c0 eps^4 t"] = rational_residual(tn["tau_per_t"] - sp.sqrt(6) * linear.c0 * eps**4)
    out["plateau transport speed = 2 (z per T)"] = rational_residual(plateau_transport_speed(tn["T_per_t"])["z_per_T"] - 2)
    ext = kink_extent()
    out["J: integration by parts"] = ext["by_parts"]
    out["J: x tanh x sech^p = -(x/p)(sech^p)'"] = ext["sech_identity"]
    out["extent = 2 sqrt(beta^2 + 2)"] = ext["extent_vs_beta"]
    out["sum alpha_k (Phi0_k, M) = alpha (1/gamma - 1/gamma*)"] = ring_force(plus, minus, gstar)["residual"]
    # an identity in gamma* (it holds for every value, so for the selected one)
    eq = gamma_equation()
    out["(L - E) dgamma/dtau = 2 alpha gamma^2 (1 - gamma/gamma*)"] = eq["paper_form_residual"]
    out["kink maps (transport) = projection, L >> E"] = kink.rationalise(
        transport_rate(plus, minus, gstar)["normalised_residual"])
    return out
