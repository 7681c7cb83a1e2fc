"""The kink-antikink solvability for a general O(eps) correction M[R] (eqs. steady, M, solva2, determine).

For any law the steady equation at the critical point reads (:mod:`derive.law.reduction`)

    R'' + R - R^3 + beta (R^2)' = K + eps M[R],   M[R] / sqrt(gamma) = sum_m P_m m(R) + (1/gamma) sum_m Q_m m(R),

with m running over a basis of differential monomials of weight 4 (R^4, R^2 R', R R'', R'^2, R''') and of
the lower weights that carry a power of eps^2 from the velocity shift or the control (R', R^2); the paper's
M (eq. M) is the special case P = (-rho41, -3 rho32, 0, rho23, -1/(4 eta)), P_R' = -1/eta, Q_R' = 1/(2 eta).
The kinks R0 = tanh(theta_pm z) and the adjoint zero mode Phi0 = sech(theta z)^(1/theta^2) depend on beta only
(:mod:`derive.traffic.kink`), so every monomial's integral (Phi0, m(R0)) is a rational function of theta in
units of I_1/|theta| (:func:`moments`, generic, computed once). Then, for each kink,

    A = sum_m P_m S_m(theta),  B = sum_m Q_m S_m(theta),  n = S_1(theta),   gamma_single = -B/A  (eq. determine),

and the two kinks share one integration constant K1: K1 n_pm + sqrt(gamma) (A_pm + B_pm/gamma) = 0 for both gives
gamma* (Cramer's rule, as :func:`derive.traffic.kink.selected_gamma`) and the ring's relaxation prefactor
alpha = 2 (B+/n+ - B-/n-) (:func:`derive.traffic.slow.ring_force`; (w+ + w-)/eta for the paper's M).

Modulo the leading-order equation (which vanishes on R0, so no solvability integral changes) R R'' and R''' are
expressed through the others (:func:`reduce_mod_leading`); the reduced M decomposes uniquely into the paper's
form with (rho23, rho32, rho41, eta) plus three terms the U, V form never produces: X_DR R' + X_RR R^2 +
X_RR_GAMMA R^2/gamma (:func:`paper_form`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mpmath
import sympy as sp

from ..core.cache import cached
from ..traffic import kink as traffic_kink

#: The monomials of M: exponents of (R, R', R'', R''') as in :mod:`derive.law.series`.
R4, R2R1, RR2, R1SQ, R3, R1, R2, ONE = (4, 0, 0, 0), (2, 1, 0, 0), (1, 0, 1, 0), (0, 2, 0, 0), (0, 0, 0, 1), (0, 1, 0, 0), \
    (2, 0, 0, 0), (0, 0, 0, 0)
BASIS = (R4, R2R1, RR2, R1SQ, R3, R1, R2, ONE)


def monomial(exps: tuple[int, ...], R: sp.Expr, z: sp.Symbol) -> sp.Expr:
    """R^e0 R'^e1 R''^e2 R'''^e3 for a profile R(z)."""
    return sp.Mul(*(sp.diff(R, z, k) ** e for k, e in enumerate(exps)))


@dataclass(frozen=True)
class Moments:
    """S_m(theta) = (|theta| / I_1) (Phi0, m(tanh(theta z))) for the basis monomials, both kinks."""

    plus: dict[tuple[int, ...], sp.Expr]  # in kink.theta_p
    minus: dict[tuple[int, ...], sp.Expr]  # in kink.theta_m


def _moments() -> Moments:
    out = []
    for th in (traffic_kink.theta_p, traffic_kink.theta_m):
        R0 = sp.tanh(th * traffic_kink.z)
        ratios = traffic_kink.moment_ratios(th)
        out.append({m: sp.factor(traffic_kink.sech_moment(monomial(m, R0, traffic_kink.z), th).subs(ratios) * sp.Abs(th))
                    for m in BASIS})
    return Moments(*out)


_SOURCES = (Path(__file__), Path(__file__).parents[1] / "traffic" / "kink.py")


@lru_cache(maxsize=1)
def moments() -> Moments:
    """The generic moment table (disk-cached, :mod:`derive.core.cache`)."""
    return cached("law-kink-moments", _SOURCES, Moments, _moments)


def moment_values(theta: mpmath.mpf) -> dict[tuple[int, ...], mpmath.mpf]:
    """S_m at a numeric kink slope theta (sign selects the kink)."""
    table = moments().plus if theta > 0 else moments().minus
    sym = traffic_kink.theta_p if theta > 0 else traffic_kink.theta_m
    return {m: mpmath.mpf(sp.lambdify(sym, e, "mpmath")(theta)) for m, e in table.items()}


def asymmetry_roots(beta: mpmath.mpf) -> tuple[mpmath.mpf, mpmath.mpf]:
    """theta_pm = (beta +- sqrt(beta^2 + 2))/2 (eq. asymmetry); theta- as -1/(2 theta+) (no cancellation)."""
    root = mpmath.sqrt(beta**2 + 2)
    t_plus = (beta + root) / 2 if beta >= 0 else 1 / (root - beta)
    return t_plus, -1 / (2 * t_plus)


@dataclass(frozen=True)
class KinkSolvability:
    """The O(eps) solvability of both kinks and what follows from it."""

    theta_plus: mpmath.mpf
    theta_minus: mpmath.mpf
    a: tuple[mpmath.mpf, mpmath.mpf]  # A+, A-
    b: tuple[mpmath.mpf, mpmath.mpf]  # B+, B-
    n: tuple[mpmath.mpf, mpmath.mpf]  # n+, n-
    gamma_plus: mpmath.mpf
    gamma_minus: mpmath.mpf
    gamma_star: mpmath.mpf
    alpha: mpmath.mpf


def solve(beta, P: dict, Q: dict) -> KinkSolvability:
    """gamma_pm, gamma* and alpha for M / sqrt(gamma) = sum P_m m + (1/gamma) sum Q_m m (mpmath numbers).

    Refuses (ValueError) a singular system: then no unique gamma* is selected."""
    tp, tm = asymmetry_roots(beta)
    sides = []
    for th in (tp, tm):
        S = moment_values(th)
        sides.append((sum(P.get(m, 0) * S[m] for m in BASIS), sum(Q.get(m, 0) * S[m] for m in BASIS), S[ONE]))
    (ap, bp, np_), (am, bm, nm) = sides
    det = np_ * bm - nm * bp
    scale = max(abs(np_ * bm), abs(nm * bp), mpmath.mpf(10) ** (-mpmath.mp.dps))
    if abs(det) <= mpmath.mpf(10) ** (10 - mpmath.mp.dps) * scale or ap == 0 or am == 0:
        raise ValueError("the kink-antikink solvability system is singular: no unique gamma* (the correction M[R] has "
                         "no diffusion term)")
    inv_gamma = (nm * ap - np_ * am) / det
    return KinkSolvability(tp, tm, (ap, am), (bp, bm), (np_, nm), -bp / ap, -bm / am, 1 / inv_gamma,
                           2 * (bp / np_ - bm / nm))


def reduce_mod_leading(P: dict, beta) -> dict[tuple[int, ...], object]:
    """P with R R'' and R''' eliminated by the leading order R'' = -R + R^3 - 2 beta R R' (K = 0 on the kinks).

    R R'' -> -R^2 + R^4 - 2 beta R^2 R';  R''' -> -R' + (3 + 4 beta^2) R^2 R' - 2 beta R'^2 + 2 beta R^2 - 2 beta R^4.
    """
    p = {m: P.get(m, 0) for m in (R4, R2R1, R1SQ, R1, R2)}
    rr2, r3 = P.get(RR2, 0), P.get(R3, 0)
    p[R2] += -rr2 + 2 * beta * r3
    p[R4] += rr2 - 2 * beta * r3
    p[R2R1] += -2 * beta * rr2 + (3 + 4 * beta**2) * r3
    p[R1SQ] += -2 * beta * r3
    p[R1] += -r3
    return p


def paper_form(P: dict, Q: dict, beta) -> dict[str, object]:
    """(rho23, rho32, rho41, eta) of eq. (M) and the three extra coefficients, from a general M (any basis).

    The paper's M reduced (:func:`reduce_mod_leading`) has R'^2: rho23 + beta/(2 eta), R^2 R': -3 rho32 -
    (3 + 4 beta^2)/(4 eta), R^4: -rho41 + beta/(2 eta), R': -3/(4 eta), R^2: -beta/(2 eta), and Q = R'/(2 eta).
    A general M is that plus X_DR R' + X_RR R^2 + X_RR_GAMMA R^2 / gamma; the decomposition is unique.
    """
    p = reduce_mod_leading(P, beta)
    q1, q2 = Q.get(R1, 0), Q.get(R2, 0)
    if q1 == 0:
        raise ValueError("M[R] has no R'/gamma term (no diffusion from the control): eta is undefined")
    inv_eta = 2 * q1
    return {
        "ETA": 1 / inv_eta,
        "RHO23": p[R1SQ] - beta * inv_eta / 2,
        "RHO32": -(p[R2R1] + (3 + 4 * beta**2) * inv_eta / 4) / 3,
        "RHO41": beta * inv_eta / 2 - p[R4],
        "X_DR": p[R1] + 3 * inv_eta / 4,
        "X_RR": p[R2] + beta * inv_eta / 2,
        "X_RR_GAMMA": q2,
    }


def paper_m(beta, rho23, rho32, rho41, eta) -> tuple[dict, dict]:
    """The paper's M (eq. M, gamma steady) as (P, Q) on the basis: for tests and the identity of paper_form."""
    P = {R1SQ: rho23, R2R1: -3 * rho32, R4: -rho41, R1: -1 / eta, R3: -1 / (4 * eta)}
    return P, {R1: 1 / (2 * eta)}
