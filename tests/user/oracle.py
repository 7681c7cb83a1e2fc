"""An independent mpmath oracle for user model files (no import of ``derive`` or ``runtime``).

It reads a model file the way README "Writing a model" describes it, and computes from the
paper's formulas alone:

* traffic family (U, V): the critical point h_c, a root of (UV)'' (section 3.2) with the
  physical rule c0 = (UV)' > 0, D_h = U'V - UV' > 0 and (UV)''' < 0; a_c = 2 c0^2 / D_h
  (eq. neutral); beta, eta, rho23, rho32, rho41 (the formulas after eq. M); theta_pm
  (eq. asymmetry); gamma_pm from the solvability condition of eq. (M) for one kink,
  gamma = -(Phi0, M1)/(Phi0, M0), Phi0 = sech(theta z)^(1/theta^2) (eq. phi0), integrals by
  mpmath.quad; the pair's gamma* with one shared integration constant,
  gamma* = (w+ + w-)/(w+/gamma+ + w-/gamma-), w = |theta|/(1 + theta^2), and the amplitude
  A = sqrt(6 gamma* c0/|(UV)'''|) (eqs. scaling, order);
* granular family (U, phi, zeta): h_c, a root of U'' with U' > 0, phi'' > 0, U''' < 0, and
  T_c = U'(h_c)^2 / phi''(h_c) (section 4).

Derivatives are taken by ``mpmath.diff`` of the model's functions (lambdified from the
file's sympy expressions), never symbolically. Semantics chosen for what users type:

* a decimal literal means that decimal: every sympy Float becomes the Rational of its
  shortest repr (0.6 -> 3/5);
* Max, Min, Abs, Heaviside, sign and Piecewise are replaced, on each interval where their
  branch does not change, by the smooth branch that is active there; roots of c0' are sought
  inside every such interval; a sign change of c0' across a branch point that would qualify is
  reported as "h_c on a non-smooth point";
* the scan covers ``h_range`` when the file gives one, else (1e-4, 1e4) on a logarithmic grid
  (any units); ``h_c_bracket`` keeps only roots inside it, ``h_c_guess`` picks the qualifying
  root nearest to it.

Whatever a file gets wrong that the paper's analysis cannot accept is raised as
:class:`OracleRefusal` with a short category (``reason``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import mpmath
import sympy as sp

DPS = 40  # working precision of every value returned
SCAN_DPS, CHECK_DPS = 20, 30  # the scan's sign of c0' counts only where these two precisions agree
DEFAULT_SCAN = (1e-4, 1e4)
POINTS_PER_DECADE = 100
X = sp.Symbol("x", real=True)  # the headway inside the oracle
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SWITCHED = (sp.Max, sp.Min, sp.Abs, sp.Heaviside, sp.sign, sp.Piecewise)


class OracleRefusal(Exception):
    """The paper's analysis does not apply to this file; ``reason`` is a short category."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass
class OracleModel:
    """A model file as the oracle reads it: sympy expressions in :data:`X` and the options."""

    path: Path
    family: str  # "traffic" or "granular"
    functions: dict[str, sp.Expr]  # U, V or U, phi
    zeta: sp.Expr | None
    h_range: tuple[float, float] | None
    h_c_bracket: tuple[float, float] | None
    h_c_guess: float | None
    converted: list[str] = field(default_factory=list)  # decimals turned into Rationals


@dataclass
class Candidate:
    h: mpmath.mpf
    piece: tuple  # the signature of the smooth branch (empty for smooth models)
    values: dict[str, mpmath.mpf]
    qualifies: bool
    on_branch_point: bool = False


# ----------------------------------------------------------------------------- loading


def load(path: str | Path) -> OracleModel:
    """Execute a model file; return its functions in X, or raise :class:`OracleRefusal`."""
    path = Path(path)
    ns: dict = {"__name__": "__oracle_model__", "__file__": str(path)}
    try:
        exec(compile(path.read_text(), str(path), "exec"), ns)
    except Exception as exc:
        raise OracleRefusal("execution", f"{type(exc).__name__}: {exc}") from None
    name = ns.get("name", path.stem)
    if not isinstance(name, str) or not _IDENT.match(name):
        raise OracleRefusal("name", f"{name!r} cannot name a Python module")
    if "U" not in ns or ("V" in ns) == ("phi" in ns):
        raise OracleRefusal("family", "define U and exactly one of V (traffic) and phi (granular)")
    family = "traffic" if "V" in ns else "granular"
    keys = ("U", "V") if family == "traffic" else ("U", "phi")
    converted: list[str] = []
    exprs = {k: _expression(k, ns[k], converted) for k in keys}
    headway = ns.get("h") if isinstance(ns.get("h"), sp.Symbol) else None
    free = set().union(*(e.free_symbols for e in exprs.values()))
    if headway is None and len(free) == 1:
        headway = next(iter(free))
    extra = free - {headway}
    if extra:
        raise OracleRefusal("free symbol", ", ".join(sorted(map(str, extra))))
    functions = {k: e.subs(headway, X) if headway is not None else e for k, e in exprs.items()}
    for k, e in functions.items():
        if e.has(sp.I) or _is_complex_valued(e):
            raise OracleRefusal("complex", f"{k} is not real")
    zeta = None
    if family == "granular":
        raw = ns.get("zeta")
        try:
            zeta = _expression("zeta", raw, converted)
        except OracleRefusal:
            raise OracleRefusal("zeta", f"zeta is not a number: {raw!r}") from None
        if zeta.free_symbols or not zeta.is_number or not zeta.is_real or not zeta > 0:
            raise OracleRefusal("zeta", f"zeta is not a positive number: {raw!r}")
    return OracleModel(path, family, functions, zeta, _pair(ns.get("h_range")), _pair(ns.get("h_c_bracket")),
                       float(ns["h_c_guess"]) if "h_c_guess" in ns else None, converted)


def _expression(key: str, value, converted: list[str]) -> sp.Expr:
    """sympify strictly, then every Float becomes the Rational of its shortest decimal repr."""
    if not isinstance(value, sp.Basic | int | float):
        raise OracleRefusal("not sympy", f"{key} is a {type(value).__name__}, not a sympy expression")
    expr = sp.sympify(value)
    if not isinstance(expr, sp.Expr):
        raise OracleRefusal("not sympy", f"{key} is not an expression")
    floats = expr.atoms(sp.Float)
    for f in floats:
        converted.append(f"{key}: {float(f)!r}")
    return expr.xreplace({f: sp.Rational(repr(float(f))) for f in floats})


def _is_complex_valued(expr: sp.Expr) -> bool:
    """True when expr has a non-zero imaginary part at a sample headway (e.g. sqrt(tanh(2) - 1))."""
    value = complex(sp.N(expr.subs(X, sp.Rational(137, 100)), 20)) if expr.free_symbols else complex(sp.N(expr, 20))
    return abs(value.imag) > 1e-15 * max(1.0, abs(value))


def _pair(value) -> tuple[float, float] | None:
    return None if value is None else (float(value[0]), float(value[1]))


# ----------------------------------------------------------------------------- smooth pieces


def switches(expr: sp.Expr) -> list[sp.Expr]:
    """The expressions whose signs select the branch of every non-smooth function in expr."""
    out: list[sp.Expr] = []
    for node in sp.preorder_traversal(expr):
        if isinstance(node, sp.Max | sp.Min):
            out += [a - b for i, a in enumerate(node.args) for b in node.args[i + 1:]]
        elif isinstance(node, sp.Abs | sp.Heaviside | sp.sign):
            out.append(node.args[0])
        elif isinstance(node, sp.Piecewise):
            for _, cond in node.args:
                out += [r.lhs - r.rhs for r in cond.atoms(sp.Rel)]
    return out


def smooth_at(expr: sp.Expr, x0: sp.Rational) -> sp.Expr:
    """expr with each non-smooth function replaced by its branch active at x = x0."""
    if not expr.has(*_SWITCHED):
        return expr

    def val(e):
        return sp.N(e.subs(X, x0), 30)

    if isinstance(expr, sp.Piecewise):
        for e, cond in expr.args:
            if bool(cond.subs(X, x0)):
                return smooth_at(e, x0)
        raise OracleRefusal("domain", f"no branch of the Piecewise holds at h = {x0}")
    args = [smooth_at(a, x0) for a in expr.args]
    if isinstance(expr, sp.Max):
        return max(args, key=val)
    if isinstance(expr, sp.Min):
        return min(args, key=val)
    if isinstance(expr, sp.Heaviside):
        return sp.Integer(1) if val(args[0]) > 0 else sp.Integer(0)
    if isinstance(expr, sp.Abs):
        return args[0] if val(args[0]) >= 0 else -args[0]
    if isinstance(expr, sp.sign):
        return sp.Integer(1) if val(args[0]) > 0 else sp.Integer(-1)
    return expr.func(*args)


def _mp(expr: sp.Expr):
    return sp.lambdify(X, expr, modules="mpmath")


# ----------------------------------------------------------------------------- derivatives


def derivatives(f, x: mpmath.mpf, order: int) -> list[mpmath.mpf]:
    """[f(x), f'(x), ..., f^(order)(x)] by mpmath.diff at the working precision."""
    return [mpmath.diff(f, x, k) for k in range(order + 1)]


def _product_derivative(u: list, v: list, k: int):
    return sum(math.comb(k, j) * u[j] * v[k - j] for j in range(k + 1))


# ----------------------------------------------------------------------------- critical point


def _grid(lo: float, hi: float) -> list[mpmath.mpf]:
    n = max(50, int(POINTS_PER_DECADE * math.log10(hi / lo)) + 1)
    return [mpmath.mpf(lo) * (mpmath.mpf(hi) / lo) ** (mpmath.mpf(i) / (n - 1)) for i in range(n)]


def _resolved_sign(g, x) -> int:
    """Sign of g(x) when its SCAN_DPS and CHECK_DPS values agree; 0 where g is below its own noise."""
    with mpmath.workdps(SCAN_DPS):
        a = g(x)
    with mpmath.workdps(CHECK_DPS):
        b = g(x)
    if b == 0 or abs(a - b) > mpmath.mpf("1e-6") * abs(b):
        return 0
    return 1 if b > 0 else -1


class _Pieces:
    """The smooth branches of a model's functions and which one is active where."""

    def __init__(self, model: OracleModel) -> None:
        self.model = model
        self.switch_fns = [_mp(s) for e in model.functions.values() for s in switches(e)]
        self.cache: dict[tuple, dict] = {}

    def signature(self, x) -> tuple:
        return tuple(mpmath.sign(s(x)) for s in self.switch_fns)

    def branch(self, sig: tuple, x) -> dict:
        """{'U': f, 'V' or 'phi': f, 'exprs': ...}: lambdified smooth branch for signature sig."""
        if sig not in self.cache:
            x0 = sp.Rational(mpmath.nstr(x, 30))
            exprs = {k: smooth_at(e, x0) for k, e in self.model.functions.items()}
            self.cache[sig] = {"exprs": exprs, **{k: _mp(e) for k, e in exprs.items()}}
        return self.cache[sig]


def _c0_prime(model: OracleModel, br: dict):
    if model.family == "traffic":
        u, v = br["U"], br["V"]
        return lambda x: mpmath.diff(lambda y: u(y) * v(y), x, 2)
    u = br["U"]
    return lambda x: mpmath.diff(u, x, 2)


def local_values(model: OracleModel, br: dict, x) -> dict[str, mpmath.mpf]:
    """Derivatives at x and the quantities of the physical rule, from one smooth branch."""
    if model.family == "traffic":
        u, v = derivatives(br["U"], x, 4), derivatives(br["V"], x, 4)
        uv = [_product_derivative(u, v, k) for k in range(5)]
        return {"U": u, "V": v, "c0": uv[1], "UV2": uv[2], "D_h": u[1] * v[0] - u[0] * v[1], "UV3": uv[3], "UV4": uv[4]}
    u, p = derivatives(br["U"], x, 4), derivatives(br["phi"], x, 2)
    return {"U": u, "phi": p, "c0": u[1], "U2": u[2], "phi2": p[2], "U3": u[3]}


def _qualifies(model: OracleModel, vals: dict) -> bool:
    if model.family == "traffic":
        return vals["c0"] > 0 and vals["D_h"] > 0 and vals["UV3"] < 0
    return vals["c0"] > 0 and vals["phi2"] > 0 and vals["U3"] < 0


def candidates(model: OracleModel) -> list[Candidate]:
    """Every root of c0' on the scan, in every smooth piece, with its verdict under the rule."""
    lo, hi = model.h_range or DEFAULT_SCAN
    pieces = _Pieces(model)
    out: list[Candidate] = []
    with mpmath.workdps(DPS):
        xs = _grid(lo, hi)
        sigs = [pieces.signature(x) for x in xs]
        signs = []
        for x, sig in zip(xs, sigs, strict=True):
            signs.append(_resolved_sign(_c0_prime(model, pieces.branch(sig, x)), x))
        last = None  # index of the last point with a resolved sign
        for i in range(len(xs)):
            if signs[i] == 0:
                continue
            if last is not None and signs[last] != signs[i]:
                out.append(_refine(model, pieces, xs, sigs, last, i))
            last = i
    return out


def _refine(model, pieces, xs, sigs, i, j) -> Candidate:
    """The root between grid points i < j where c0' changes sign."""
    if sigs[i] == sigs[j]:
        br = pieces.branch(sigs[i], xs[i])
        root = mpmath.findroot(_c0_prime(model, br), (xs[i], xs[j]), solver="anderson")
        vals = local_values(model, br, root)
        return Candidate(root, sigs[i], vals, _qualifies(model, vals))
    # the sign change straddles a branch point: locate it, judge both one-sided branches
    s = pieces.switch_fns
    k = next(n for n in range(len(s)) if sigs[i][n] != sigs[j][n])
    point = mpmath.findroot(s[k], (xs[i], xs[j]), solver="anderson")
    left = local_values(model, pieces.branch(sigs[i], xs[i]), point)
    right = local_values(model, pieces.branch(sigs[j], xs[j]), point)
    both = _qualifies(model, left) and _qualifies(model, right)
    return Candidate(point, (sigs[i], sigs[j]), {"left": left, "right": right}, both, on_branch_point=True)


def critical_point(model: OracleModel) -> Candidate:
    """The one qualifying root (after h_c_bracket / h_c_guess), or raise OracleRefusal."""
    found = candidates(model)
    if model.h_c_bracket:
        a, b = model.h_c_bracket
        found = [c for c in found if a <= c.h <= b]
    good = [c for c in found if c.qualifies]
    if model.h_c_guess is not None and len(good) > 1:
        good = [min(good, key=lambda c: abs(c.h - model.h_c_guess))]
    if not good:
        roots = ", ".join(mpmath.nstr(c.h, 8) for c in found) or "none"
        raise OracleRefusal("no critical point", f"roots of c0' at {roots}; none qualifies")
    if len(good) > 1:
        raise OracleRefusal("several", ", ".join(mpmath.nstr(c.h, 8) for c in good))
    if good[0].on_branch_point:
        raise OracleRefusal("not smooth", f"h_c = {mpmath.nstr(good[0].h, 12)} is a branch point")
    return good[0]


def check_monotone(model: OracleModel) -> None:
    """U non-decreasing, V non-increasing on the scan (README), each on its own smooth branch."""
    lo, hi = model.h_range or DEFAULT_SCAN
    pieces = _Pieces(model)
    want = {"U": 1, "V": -1} if model.family == "traffic" else {"U": 1}
    with mpmath.workdps(DPS):
        for x in _grid(lo, hi)[::4]:
            br = pieces.branch(pieces.signature(x), x)
            for k, direction in want.items():
                sgn = _resolved_sign(lambda y, f=br[k]: mpmath.diff(f, y), x)
                if sgn == -direction:
                    word = "increasing" if direction == 1 else "non-increasing"
                    raise OracleRefusal("monotone", f"{k} is not {word} at h = {mpmath.nstr(x, 6)}")


# ----------------------------------------------------------------------------- kinks (traffic)


def kink_coefficients(vals: dict) -> dict[str, mpmath.mpf]:
    """beta, eta, rho23, rho32, rho41 of the formulas after eq. (M), from the derivatives at h_c."""
    u, v = vals["U"], vals["V"]
    c0, dh, uv3, uv4 = vals["c0"], vals["D_h"], vals["UV3"], vals["UV4"]
    dh1 = u[2] * v[0] - u[0] * v[2]  # D_h'
    dh2 = u[3] * v[0] + u[2] * v[1] - u[1] * v[2] - u[0] * v[3]  # D_h''
    root = mpmath.sqrt(c0 * abs(uv3))
    return {
        "BETA": 3 * dh1 / (2 * root),
        "ETA": c0 / (mpmath.sqrt(6) * dh),
        "RHO23": 3 * mpmath.sqrt(6) * u[1] * v[1] / root,
        "RHO32": mpmath.sqrt(mpmath.mpf(3) / 2) * dh2 / abs(uv3),
        "RHO41": mpmath.sqrt(3 * c0) * uv4 / (2 * mpmath.sqrt(2 * abs(uv3) ** 3)),
    }


def solvability_integrals(theta, k: dict) -> dict[str, mpmath.mpf]:
    """(Phi0, 1), (Phi0, M0) and (Phi0, M1) for R0 = tanh(theta z), M = sqrt(gamma) (M0 + M1/gamma).

    From eq. (M) without the gamma-dot terms: M0 = rho23 R'^2 - rho32 (R^3)' - rho41 R^4
    - (4 R' + R''')/(4 eta), M1 = R'/(2 eta). R0's derivatives by hand: R' = theta s,
    R''' = -2 theta^3 s (1 - 3 R^2), s = 1 - R^2.
    """
    eta = k["ETA"]
    p = 1 / theta**2

    def phi0(z):
        return mpmath.sech(theta * z) ** p

    def m0(z):
        r = mpmath.tanh(theta * z)
        s = 1 - r * r
        r1, r3 = theta * s, -2 * theta**3 * s * (1 - 3 * r * r)
        return k["RHO23"] * r1**2 - k["RHO32"] * 3 * r * r * r1 - k["RHO41"] * r**4 - (4 * r1 + r3) / (4 * eta)

    def m1(z):
        r = mpmath.tanh(theta * z)
        return theta * (1 - r * r) / (2 * eta)

    line = [-mpmath.inf, 0, mpmath.inf]
    return {
        "P": mpmath.quad(phi0, line),
        "Q0": mpmath.quad(lambda z: phi0(z) * m0(z), line),
        "Q1": mpmath.quad(lambda z: phi0(z) * m1(z), line),
    }


def traffic_constants(model: OracleModel) -> dict[str, mpmath.mpf]:
    """H_C, A_C, C0, BETA, ..., GAMMA_PLUS/MINUS, GAMMA_STAR, AMPLITUDE at DPS digits."""
    check_monotone(model)
    cp = critical_point(model)
    with mpmath.workdps(DPS):
        vals = cp.values
        k = kink_coefficients(vals)
        beta = k["BETA"]
        out = {"H_C": cp.h, "C0": vals["c0"], "HIROTA": vals["D_h"], "UV3": vals["UV3"],
               "A_C": 2 * vals["c0"] ** 2 / vals["D_h"], **k}
        ints, gammas, weights = {}, {}, {}
        for sign, tag in ((1, "PLUS"), (-1, "MINUS")):
            theta = (beta + sign * mpmath.sqrt(beta**2 + 2)) / 2
            ints[tag] = solvability_integrals(theta, k)
            gammas[tag] = -ints[tag]["Q1"] / ints[tag]["Q0"]
            weights[tag] = abs(theta) / (1 + theta**2)
            out[f"THETA_{tag}"], out[f"GAMMA_{tag}"] = theta, gammas[tag]
        wp, wm = weights["PLUS"], weights["MINUS"]
        out["GAMMA_STAR"] = (wp + wm) / (wp / gammas["PLUS"] + wm / gammas["MINUS"])
        # the same gamma* with the shared integration constant K1 eliminated directly:
        # K1 P_pm + Q0_pm + Q1_pm / gamma = 0 for both kinks
        a, b = ints["PLUS"], ints["MINUS"]
        out["GAMMA_STAR_K1"] = (a["P"] * b["Q1"] - b["P"] * a["Q1"]) / (b["P"] * a["Q0"] - a["P"] * b["Q0"])
        out["AMPLITUDE"] = mpmath.sqrt(6 * out["GAMMA_STAR"] * vals["c0"] / abs(vals["UV3"]))
    return out


def granular_constants(model: OracleModel) -> dict[str, mpmath.mpf]:
    """H_C, C0 = U'(h_c), PHI2 = phi''(h_c), U3 and T_C = U'^2/phi'' at DPS digits."""
    check_monotone(model)
    cp = critical_point(model)
    vals = cp.values
    with mpmath.workdps(DPS):
        return {"H_C": cp.h, "C0": vals["c0"], "PHI2": vals["phi2"], "U3": vals["U3"],
                "T_C": vals["c0"] ** 2 / vals["phi2"], "ZETA": mpmath.mpf(sp.N(model.zeta, DPS + 5))}


def constants(path: str | Path) -> dict[str, mpmath.mpf]:
    """The oracle's constants for a model file (either family), or raise OracleRefusal."""
    model = load(path)
    return traffic_constants(model) if model.family == "traffic" else granular_constants(model)


def non_smooth_points(model: OracleModel) -> list[mpmath.mpf]:
    """Where some branch of a Max/Min/Abs/Heaviside/sign/Piecewise changes on the scan."""
    lo, hi = model.h_range or DEFAULT_SCAN
    pieces = _Pieces(model)
    out = []
    with mpmath.workdps(DPS):
        xs = _grid(lo, hi)
        sigs = [pieces.signature(x) for x in xs]
        for i in range(len(xs) - 1):
            if sigs[i] != sigs[i + 1]:
                k = next(n for n in range(len(sigs[i])) if sigs[i][n] != sigs[i + 1][n])
                out.append(mpmath.findroot(pieces.switch_fns[k], (xs[i], xs[i + 1]), solver="anderson"))
    return out


if __name__ == "__main__":  # python tests/user/oracle.py MODEL.py ...: print the oracle's values
    import sys

    for arg in sys.argv[1:]:
        try:
            values = constants(arg)
        except OracleRefusal as exc:
            print(f"{arg}: refuse ({exc})")
            continue
        print(arg)
        for key, value in values.items():
            print(f"  {key:14s} {mpmath.nstr(value, 30)}")
