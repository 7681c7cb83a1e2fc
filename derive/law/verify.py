"""Independent numerical checks of a law's derivation: its VERIFICATION record.

None of these reuses the symbolic algebra it checks: the slopes of F are mpmath's numerical
derivatives of F itself (not sympy's), V_e is a root of F(h, 0, v, h) found by mpmath (not the
closed form nor the reduced G), the long-wave coefficient k_2 is Re lambda(theta) / theta^2 of the
exact slow root at a small theta, the Wilson & Ward (2011) criterion is evaluated from the numerical
slopes, and the symbolic identities of :mod:`derive.law.linear` are decided exactly.
"""

from __future__ import annotations

import mpmath
import sympy as sp

from ..core.checks import accept, record, record_identities, rel
from ..core.precision import WORKING_DPS
from . import linear
from .derivation import LawDerivation
from .reduction import verify_reduction
from .variables import VARIABLES

_THETA = "1e-10"  # made an mpf at the working precision where used (not at import: the ambient precision varies)


class Oracle:
    """F of the law as an mpmath function of (h, dv, v, h_back, control), the other parameters at their values."""

    def __init__(self, der: LawDerivation) -> None:
        others = {k: val for k, val in der.params.items() if k != der.control}
        self.f = sp.lambdify((*VARIABLES, der.control), der.F.xreplace(others), "mpmath")

    def speed(self, x, p, guess):
        x = mpmath.mpf(x)
        return mpmath.findroot(lambda y: self.f(x, 0, y, x, p), mpmath.mpf(guess))

    def slopes(self, x, p, speed):
        """(F_h, F_dv, F_v, F_hb) by numerical differentiation of F (central, one-sided in dv for a step)."""
        x, s = mpmath.mpf(x), mpmath.mpf(speed)
        f = self.f
        return (mpmath.diff(lambda y: f(y, 0, s, x, p), x), _dv_slope(lambda y: f(x, y, s, x, p)),
                mpmath.diff(lambda y: f(x, 0, y, x, p), s), mpmath.diff(lambda y: f(x, 0, s, y, p), x))

    def k2(self, x, p, guess):
        """Re lambda(theta) / theta^2 of the exact slow root at a small theta (the long-wave coefficient k_2)."""
        speed = self.speed(x, p, guess)
        fh, fdv, fv, fhb = self.slopes(x, p, speed)
        theta = mpmath.mpf(_THETA)
        z = mpmath.expj(theta) - 1
        b, c = fv + fdv * z, fh * z + fhb * (1 - mpmath.expj(-theta))
        lam = 2 * c / (mpmath.sqrt(b * b + 4 * c) - b)
        return lam.real / theta**2


def _dv_slope(g):
    """The mean of the one-sided slopes at dv = 0 (equal for a smooth F; sympy's Heaviside(0) = 1/2 convention)."""
    step = mpmath.mpf(10) ** (-WORKING_DPS // 3)
    return (g(step) - g(-step)) / (2 * step)


def verify_law(der: LawDerivation) -> dict[str, dict]:
    """Run every check; return the VERIFICATION record or raise VerificationError."""
    out: dict[str, dict] = {}
    record_identities(out, {"string criterion reduces to Wilson & Ward (2011) without h_back": linear.wilson_ward_residual(),
                            "k_2 = -S / F_v^3 (string instability iff S > 0)": linear.k2_residual()})
    with mpmath.workdps(WORKING_DPS):
        oracle = Oracle(der)
        c = der.constants
        x, p = c["H_LINEAR"], (c["CONTROL_C"] if der.critical.kind != "none" else
                               mpmath.mpf(sp.N(der.params[der.control], WORKING_DPS)))
        speed = oracle.speed(x, p, c["V_C"] if der.critical.kind != "none" else 1)
        if der.critical.kind != "none":
            record(out, "V_C: root of F(h_c, 0, v, h_c) by mpmath (not the closed form / reduced G)", rel(c["V_C"], speed),
                   1e-25, "mpmath.findroot on F itself")
        for name, numeric in zip(("F_H", "F_DV", "F_V", "F_HB"), oracle.slopes(x, p, speed), strict=True):
            record(out, f"{name}: numerical derivative of F", abs(c[name] - numeric) / max(1, abs(numeric)), 1e-10,
                   "mpmath.diff of F at the uniform flow")
        c0 = mpmath.diff(lambda y: oracle.speed(y, p, speed), x)
        record(out, "C0: V_e'(h) by differentiating the root V_e", rel(c["C0"], c0), 1e-15, "mpmath.diff of findroot")
        fh, fdv, fv, fhb = oracle.slopes(x, p, speed)
        if not der.has_back:
            ww = fh - (fv**2 / 2 - fdv * fv)
            s_value = sp.N(der.S.xreplace({k: val for k, val in der.params.items() if k != der.control}).xreplace(
                {VARIABLES[0]: x, VARIABLES[2]: speed, der.control: p}), WORKING_DPS)
            record(out, "string index vs Wilson & Ward: S = F_h (F_h - F_v^2/2 + F_dv F_v)",
                   abs(mpmath.mpf(s_value) - fh * ww) / max(1, abs(fh * ww)), 1e-10, "numerical slopes, W&W 2011 eq.")
        if der.critical.kind != "none":
            k2 = oracle.k2(x, p, speed)
            scale = abs(c["C0"]) ** 2 / abs(c["F_V"])
            record(out, "CONTROL_C: Re lambda(theta)/theta^2 -> 0 on the neutral curve (exact slow root)",
                   abs(k2) / scale, 1e-12, "exact ring dispersion at theta = 1e-10, numerical slopes")
            _check_critical(der, oracle, out)
        _check_dispersion(der, fh, fdv, fv, fhb, out)
    if der.reduction is not None:  # the reduction's own independent checks (derive.law.reduction_checks), at a fixed
        with mpmath.workdps(WORKING_DPS):  # ambient precision: the record must not depend on the caller's mp.dps
            F = der.reduction_F if der.reduction_F is not None else der.F  # the branch the reduction expanded
            if F != der.F:
                _check_branch(der, F, out)
            out.update(verify_reduction(F, der.critical_params, der.critical.h, der.critical.v, der.reduction,
                                        control=der.control, dps=30))
    return accept(der, out)


def _check_branch(der: LawDerivation, branch: sp.Expr, out: dict) -> None:
    """The non-smooth functions' branches the reduction expanded (derive.law.local_branch) equal F at states around the
    critical one, each of h, dv, v, h_back moved by +-1e-6 of the state's size on its own and all together."""
    from .variables import dv, h, h_back, v

    base = {h: der.critical.h, dv: mpmath.mpf(0), v: der.critical.v, h_back: der.critical.h}
    size = max(abs(der.critical.h), abs(der.critical.v), 1)
    params = {k: mpmath.mpf(sp.N(x, WORKING_DPS)) for k, x in der.critical_params.items()}
    free = sorted(der.F.free_symbols | branch.free_symbols, key=sp.default_sort_key)
    f_full, f_branch = (sp.lambdify(free, e, "mpmath") for e in (der.F, branch))
    worst = mpmath.mpf(0)
    moves = [{x: s} for x in base for s in (1, -1)] + [dict.fromkeys(base, 1), dict.fromkeys(base, -1)]
    for move in moves:
        state = {**params, **{x: base[x] + move.get(x, 0) * mpmath.mpf("1e-6") * size for x in base}}
        args = [state[x] for x in free]
        worst = max(worst, abs(f_full(*args) - f_branch(*args)) / max(1, abs(f_full(*args))))
    record(out, "REDUCTION: F's branches at the critical state equal F around it", worst, 1e-20,
           "F and its branch (derive.law.local_branch) at 10 states 1e-6 away, mpmath")


def _check_critical(der: LawDerivation, oracle: Oracle, out: dict) -> None:
    c = der.constants
    x, p = c["H_C"], c["CONTROL_C"]
    if der.critical.kind == "inflection":
        ve2 = mpmath.diff(lambda y: oracle.speed(y, p, c["V_C"]), x, 2)
        record(out, "H_C: V_e''(h_c) = 0 (numerical second derivative of the root V_e)",
               abs(ve2) / max(abs(c["C0"]) / x, mpmath.mpf(10) ** -30), 1e-12, "mpmath.diff of findroot")
        return

    def neutral(y):
        return mpmath.findroot(lambda q: oracle.k2(y, q, c["V_C"]), p)

    with mpmath.workdps(30):
        slope = mpmath.diff(neutral, x)
    record(out, "H_C: dp_n/dh = 0 (the neutral curve from the exact dispersion relation, differentiated)",
           abs(slope) * x / p, 1e-8, "findroot of k_2(h, p) = 0, mpmath.diff")


def _branch_point_distance(a, b, c) -> mpmath.mpf:
    """The smallest |z| of a z^2 + b z + c = 0 (inf where there is none), in closed form: the stable pair of roots
    q / a and c / q with q = -(b + sign(b) sqrt(b^2 - 4 a c)) / 2 (a double root made mpmath.polyroots fail: the law
    F = a (V - v) + b |dv|, internal error)."""
    if a == 0 and b == 0:
        return mpmath.inf
    root = mpmath.sqrt(mpmath.mpc(b * b - 4 * a * c))
    q = -(b + (root if mpmath.re(mpmath.conj(b) * root) >= 0 else -root)) / 2
    roots = ([q / a] if a != 0 else []) + ([c / q] if q != 0 else [])
    return min((abs(z) for z in roots), default=mpmath.inf)


def _check_dispersion(der: LawDerivation, fh, fdv, fv, fhb, out: dict) -> None:
    """The long-wave series against the exact slow root at a theta well inside the series' radius: the branch point
    nearest 0 of the root, (F_v + F_dv z)^2 + 4 (F_h + F_hb) z = 0 with z ~ i theta (at a steep V_e, V_e' >> |F_v|,
    the radius is far below 1e-3)."""
    theta = min(mpmath.mpf("1e-3"), _branch_point_distance(fdv**2, 2 * fv * fdv + 4 * (fh + fhb), fv**2) / 250)
    z = mpmath.expj(theta) - 1
    b, cc = fv + fdv * z, fh * z + fhb * (1 - mpmath.expj(-theta))
    exact = 2 * cc / (mpmath.sqrt(b * b + 4 * cc) - b)
    series = sum(k * theta**j for j, k in enumerate(der.dispersion))
    record(out, "DISPERSION: sum k_j theta^j vs the exact slow root (theta = min(1e-3, radius / 250))",
           abs(series - exact) / abs(exact), 1e-9, f"exact quadratic root with numerical slopes at theta = "
           f"{mpmath.nstr(theta, 3)}")
