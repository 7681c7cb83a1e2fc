"""Code generation: a derivation becomes ``generated/NAME.py``, importable without sympy.

The module holds the constants (doubles plus 30-digit strings), the VERIFICATION record and
numba functions. The lattice right-hand side is one per-site kernel (U and V of one headway,
their common subexpressions shared by sympy's cse) applied by a fixed loop, so compile
time does not depend on N (DESIGN.md, lessons from JiTCODE and PyDy). Files are written
atomically; the VERIFICATION block and the version line are the only parts that may
differ between two runs on the same model (see :func:`drift_view`).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import mpmath
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from . import __version__
from .granular import GRANULAR_CONSTANTS, GranularDerivation
from .model import H
from .paper import is_paper_granular_model, is_paper_traffic_model
from .traffic import TrafficDerivation

DIGITS = 30
VERIFICATION_BEGIN = "# --- VERIFICATION: measured residuals of this run (not compared by --check) ---"
VERIFICATION_END = "# --- end of VERIFICATION ---"
_VERSION_PREFIX = "# derive "

#: Constants exported for the traffic family, in this order (DESIGN.md contract).
TRAFFIC_CONSTANTS = (
    "H_C", "A_C", "C0", "HIROTA", "UV3", "UV4", "BETA", "ETA", "RHO23", "RHO32", "RHO41",
    "THETA_PLUS", "THETA_MINUS", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "ALPHA",
    "AMPLITUDE_FACTOR", "AMPLITUDE",
    "I0_PLUS", "I1_PLUS", "I2_PLUS", "I0_MINUS", "I1_MINUS", "I2_MINUS",
)  # fmt: skip


class _Printer(PythonCodePrinter):
    """Python code with math.* calls, floats at full (30-digit) precision, and tanh as _tanh."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "standard": "python3"})

    def _print_tanh(self, expr: sp.Expr) -> str:
        return f"_tanh({self._print(expr.args[0])})"


#: Coefficients of tanh(w) ~ w P(w^2)/Q(w^2) on |w| <= ln2/4, constant terms first: the (2,2)
#: minimax rational in relative error (4.9e-18), computed by derive/tanh_fit.py (whose fit()
#: the tests re-run against these literals); its P(0) = 1 - 4.9e-18 is 1 in double.
_TANH_P = ("1", "0.1110990569848395724385146", "0.001057398053451855068111187")
_TANH_Q = ("1", "0.4444323903181648107757657", "0.01586819482833336111475875")
#: Beyond |x| = 22 tanh rounds to +-1 (1 - tanh 22 = 1.6e-19), and the clamp keeps 2^k finite.
_TANH_CLAMP = 22.0
_ROUNDER = 1.5 * 2.0**52  # t = a c + 1.5 2^52 rounds a c to an integer k held in t's low mantissa bits


def _tanh_source() -> str:
    """The emitted ``_tanh``: straight-line arithmetic that LLVM vectorises, to 3.5 ulp.

    numba's math.tanh is a scalar libm call, and PyPI's llvmlite has no SVML, so a loop
    calling it stays scalar (70 ns per car per RK4 step). The kernel instead reduces the
    argument by multiples of ln2/2, where tanh has an exact rational form:

    * a = min(|x|, 22) = k ln2/2 + w with k = round(2a/ln2), |w| <= ln2/4. k comes from the
      rounding constant 1.5 2^52 (no float-to-int conversion, which does not vectorise well,
      and NaN stays harmless); w is one multiply-add. When it is not fused the product
      k ln2/2 is rounded, but the slope of tanh falls like e^{-2a} while that error grows
      like a: at most about half an ulp more (k = 1).
    * tanh(w) = w P/Q, the minimax rational above (exact to 0.04 ulp; the rest is rounding).
    * tanh(a) = (T + tanh w)/(1 + T tanh w) with T = tanh(k ln2/2) = (2^k - 1)/(2^k + 1).
      Multiplied out, tanh(a) = (d E + wP)/(d E + Q) with d = (2^k - 1)/2, E = Q + wP; d is
      exact, built from k's bits as 2^(k-1) - 1/2, and is exactly 0 for k = 0, so small |x|
      is w P/Q with no cancellation (subnormals included). For large k the rounding of d E
      cancels between numerator and denominator.
    * The sign of x is put back with copysign (an odd function, so tanh(-x) = -tanh(x)
      exactly, and the formula is only used where it is most accurate, a >= 0).

    Measured against mpmath: at most 3.45 ulp, mean 0.44, over 10^6 points of the real line
    (subnormals included) and 3 10^6 in the worst region, k = 1 with w near -ln2/4, where
    the numerator d E + wP loses a factor 2 to cancellation. It needs no fast-math beyond
    FAST (in particular no reassociation, which would fold t - 1.5 2^52 away). About 20
    vector operations and one division: 2.7 ns per value in a vectorised loop against 6.6 ns
    for the expm1 Taylor series it replaces (which was also 16 ulp off on subnormals).
    """
    p = [repr(float(mpmath.mpf(c))) for c in _TANH_P]
    q = [repr(float(mpmath.mpf(c))) for c in _TANH_Q]
    assert p[0] == q[0] == "1.0"
    two_over_ln2, half_ln2 = float(2 / mpmath.log(2)), float(mpmath.log(2) / 2)
    half_exponent = 1022 << 52  # bits of 2^-1: adding k << 52 gives the bits of 2^(k-1)
    lines = [
        "@njit(cache=True, fastmath=FAST, error_model='numpy', inline='always')",
        "def _tanh(x):",
        '    """tanh(x) to 3.5 ulp, vectorisable (see derive/emit.py); NaN stays NaN, tanh(+-inf) = +-1."""',
        "    a = abs(x)",
        f"    a = {_TANH_CLAMP!r} if a > {_TANH_CLAMP!r} else a  # a NaN compares false and stays",
        f"    t = a * {two_over_ln2!r} + {_ROUNDER!r}  # 1.5 2^52 + k, k = round(2a/ln2)",
        f"    kf = t - {_ROUNDER!r}",
        f"    w = a - kf * {half_ln2!r}  # a = k ln2/2 + w, |w| <= ln2/4",
        "    u = w * w",
        f"    wp = w * u * ({p[2]} * u + {p[1]}) + w  # w P(w^2)",
        f"    q = ({q[2]} * u + {q[1]}) * u + 1.0  # Q(w^2); tanh(w) = wP/Q",
        f"    d = np.int64((np.float64(t).view(np.int64) << 52) + {half_exponent}).view(np.float64) - 0.5  # (2^k - 1)/2",
        "    e = d * (q + wp)",
        "    return math.copysign((e + wp) / (e + q), x)",
    ]
    return "\n".join(lines) + "\n"


def _code(expr: sp.Expr) -> str:
    return _Printer().doprint(expr)


def _kernel(name: str, args: list[sp.Symbol], outputs: list[sp.Expr], doc: str, decorator: str) -> str:
    """A function computing several expressions of the same arguments with shared subexpressions."""
    numeric = [sp.sympify(e).evalf(DIGITS) for e in outputs]
    replacements, reduced = sp.cse(numeric, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [decorator, f"def {name}({', '.join(map(str, args))}):", f'    """{doc}"""']
    lines += [f"    {sym} = {_code(expr)}" for sym, expr in replacements]
    result = ", ".join(_code(e) for e in reduced)
    lines.append(f"    return {result}")
    return "\n".join(lines) + "\n"


def source_label(path: str) -> str:
    """The model path as recorded: relative to the working directory when inside it."""
    p = Path(path).resolve()
    try:
        return p.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def _num(x) -> str:
    return mpmath.nstr(x, DIGITS, min_fixed=-4, max_fixed=6) if x != 0 else "0.0"


def _float(x) -> str:
    return repr(float(x))


def _header(m, family: str, equation: list[str], functions: dict[str, sp.Expr]) -> list[str]:
    """Header comment, docstring and imports of a generated module (both families)."""
    src = source_label(m.source)
    lines = [
        f"# GENERATED by `python -m derive {src}` -- do not edit; regenerate with that command.",
        f"# source model: {src}",
        f"# model sha256: {m.sha256}",
        f"{_VERSION_PREFIX}{__version__}, sympy {sp.__version__}, mpmath {mpmath.__version__}",
        f'"""Derived constants and compiled kernels for the {family} model {m.name!r}.',
        "",
        *equation,
        *[f"    {name}(h) = {expr}" for name, expr in functions.items()],
    ]
    if m.parameters:
        lines.append("    " + ", ".join(f"{k} = {v}" for k, v in m.parameters.items()))
    if m.description:
        lines += ["", m.description]
    lines += ["", f"The derivation and its checks are explained in {m.name}.md beside this file.", '"""', "",
              "import cmath", "import math", "", "import numpy as np", "from numba import njit", "",
              "# fast-math flags that allow vectorised (SVML) transcendental functions but keep NaN and",
              "# infinity semantics, so that the integrator's blow-up checks stay valid",
              'FAST = {"nsz", "arcp", "contract", "afn"}', ""]
    return lines


def _model_block(m, family: str, functions: dict[str, sp.Expr], is_paper: bool, paper_note: str) -> list[str]:
    params = ", ".join(f"{k!r}: {_float(v)}" for k, v in m.parameters.items())
    funcs = ", ".join(f"{k!r}: {str(v)!r}" for k, v in functions.items())
    return [
        "MODEL = {",
        f"    'name': {m.name!r},",
        f"    'family': {family!r},",
        f"    'source': {source_label(m.source)!r},",
        f"    'sha256': {m.sha256!r},",
        f"    'functions': {{{funcs}}},",
        f"    'parameters': {{{params}}},",
        f"    'is_paper_model': {is_paper!r},  # {paper_note}",
        f"    'derive_version': {__version__!r},",
        "}",
        "",
    ]


def _constants_block(names, constants: dict) -> list[str]:
    return [f"{name} = {_float(constants[name])}" for name in names] + [""]


def _constants_30_block(names, constants: dict) -> list[str]:
    return ["CONSTANTS_30 = {", *[f"    {name!r}: {_num(constants[name])!r}," for name in names], "}"]


def _dispersion_block(dispersion, where: str) -> list[str]:
    disp = ", ".join(f"complex({_float(k.real)}, {_float(k.imag)})" for k in dispersion)
    return [f"# sigma_+ = sum_j DISPERSION[j] theta^j at {where}, theta = q h (exact long-wave coefficients)",
            f"DISPERSION = ({disp})", ""]


def _verification_block(verification: dict) -> list[str]:
    lines = [VERIFICATION_BEGIN, "VERIFICATION = {"]
    for name, rec in verification.items():
        lines.append(f"    {name!r}: {{'residual': {rec['residual']!r}, 'tolerance': {rec['tolerance']!r},")
        lines.append(f"        'method': {rec['method']!r}}},")
    return [*lines, "}", VERIFICATION_END, "", ""]


_INLINE_FAST = "@njit(cache=True, fastmath=FAST, error_model='numpy', inline='always')"


def render_traffic_module(der: TrafficDerivation) -> str:
    """The text of ``generated/NAME.py`` for a verified traffic derivation."""
    m = der.model
    y = sp.Symbol("y")
    U, V = der.U.subs(H, y), der.V.subs(H, y)
    uv = der.U * der.V
    c0_h = sp.diff(uv, H)
    d_h = sp.diff(der.U, H) * der.V - der.U * sp.diff(der.V, H)
    njit = "@njit(cache=True, error_model='numpy')"
    functions = {"U": der.U, "V": der.V}
    lines = _header(m, "traffic", ["x_n'' = a [U(x_{n+1} - x_n) V(x_n - x_{n-1}) - x_n'], in headway form (eq. rOV2):"],
                    functions)
    lines += _model_block(m, "traffic", functions, is_paper_traffic_model(m), "eq. (back) with f0 = 1/(1 + tanh 2)")
    lines += _constants_block(TRAFFIC_CONSTANTS, der.constants)
    lines.append("# C_mn of eq. (N[r]): N[r]/a = sum s^n C_mn d_x^n r^m + remainders (s = lattice spacing)")
    lines.append("C_MN = {")
    for key, val in sorted(der.c_mn.items()):
        lines.append(f"    {key}: {_float(val)},")
    lines.append("}")
    lines.append("N_REMAINDERS = {")
    for key, poly in sorted(der.remainders.items()):
        text = str(poly.evalf(17)).replace("r1", "r'").replace("r2", "r''").replace("r3", "r'''")
        lines.append(f"    {key}: {text!r},")
    lines.append("}")
    lines.append("")
    lines += _dispersion_block(der.dispersion, "(a_c, h_c)")
    lines += _constants_30_block(TRAFFIC_CONSTANTS, der.constants)
    lines.append("C_MN_30 = {")
    for key, val in sorted(der.c_mn.items()):
        lines.append(f"    {key}: {_num(val)!r},")
    lines.append("}")
    lines.append("")
    lines += _verification_block(der.verification)
    body = "\n".join(lines) + "\n"

    h = sp.Symbol("h")
    funcs = [
        _kernel("U", [y], [U], "Optimal velocity U of the headway ahead.", njit),
        _kernel("V", [y], [V], "Factor V of the headway behind (V = 1: the OV model).", njit),
        _kernel("site", [y], [U, V], "U(y) and V(y) with their common subexpressions shared.", _INLINE_FAST),
        _kernel("site_slopes", [y], [sp.diff(U, y), sp.diff(V, y)], "U'(y) and V'(y) (for Newton solvers).", njit),
        _kernel("neutral_curve", [h], [(2 * c0_h**2 / d_h).subs(H, h)],
                "a_n(h) = 2 (UV)'^2 / D_h[U, V], eq. (neutral).", njit),
        _kernel("linear_coefficients", [h], [c0_h.subs(H, h), d_h.subs(H, h)],
                "(c0, D_h) = ((UV)', U'V - UV') at headway h.", njit),
    ]
    body += _tanh_source() + "\n\n" + "\n\n".join(funcs)
    body += _TRAFFIC_TEMPLATE
    return body


def _prefer_tanh(expr: sp.Expr) -> sp.Expr:
    """Even powers of sech written through tanh (sech^2 = 1 - tanh^2), so that phi' of the
    paper's sech^2 costs one vectorisable tanh and no cosh."""
    def even_sech(e):
        return e.is_Pow and isinstance(e.base, sp.sech) and e.exp.is_integer and e.exp.is_even

    return expr.replace(even_sech, lambda e: (1 - sp.tanh(e.base.args[0]) ** 2) ** (e.exp / 2))


#: Largest multiple n of the shared angle accepted by :func:`shared_tanh_forms`: tanh(n X) is a
#: rational of degree |n| in tanh X, so larger n would make long kernels for little gain.
_SHARED_MAX_MULTIPLE = 4


def _tanh_sum(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """tanh(x + y) from a = tanh x, b = tanh y (exact; the denominator 1 + ab > 0 for real x, y)."""
    return (a + b) / (1 + a * b)


def _tanh_multiple(n: int, s: sp.Expr) -> sp.Expr:
    """tanh(n X) from s = tanh X by repeated addition (tanh is odd, so n < 0 flips the sign)."""
    out = sp.Integer(0)
    for _ in range(abs(n)):
        out = _tanh_sum(out, s)
    return out if n >= 0 else -out


def _affine(arg: sp.Expr, var: sp.Symbol):
    """(a, b) with arg = a var + b, a a nonzero rational and b a real constant; None otherwise."""
    a, b = sp.expand(arg).as_independent(var, as_Add=True)[::-1]
    a = sp.simplify(a / var)
    if a.free_symbols or not (a.is_Rational and a != 0) or b.free_symbols or not b.is_real:
        return None
    return a, b


def shared_tanh_forms(U: sp.Expr, dphi: sp.Expr, y: sp.Symbol):
    """Bond and site terms of eq. (1d_powder) through one tanh per site, when the model allows it.

    The stepper needs, per particle and RK4 stage, U~(m_i) at the bond midpoint
    m_i = (y_i + y_{i+1})/2 and phi'(y_i) at the site. Written through tanh (see
    :func:`_prefer_tanh`) these are two tanh evaluations, the dominant cost of a step. If
    every tanh in U~(m) has an argument a_j m + b_j and every tanh in phi'(y) one c_k y + d_k,
    with rational slopes that are integer multiples of one g (a_j/2 = n_j g, c_k = n_k g),
    then with X = g y + o and s = tanh X, one per site, the exact identities
    tanh(x + y) = (tanh x + tanh y)/(1 + tanh x tanh y) and tanh(n X) (repeated addition)
    give tanh(a_j m + b_j) = tanh(n_j X_i + n_j X_{i+1} + (b_j - 2 n_j o)) and
    tanh(c_k y + d_k) = tanh(n_k X + (d_k - n_k o)) as rationals in s_i, s_{i+1} and the
    constants tanh(b_j - 2 n_j o), tanh(d_k - n_k o). The offset o = b_1/(2 n_1) makes the
    first bond tanh constant-free, so at the bonds (evaluated near h_c) there is no
    cancellation against a constant. All denominators are products of 1 + ab with |a|, |b| < 1,
    so they are positive and the forms are finite for every real y (|s| <= 1); the
    addition formulas are accurate in absolute error, which is what the rhs needs.

    Returns None when the model has no such structure (no tanh, another function of the
    variable, a non-affine or irrational-slope argument, or |n| > _SHARED_MAX_MULTIPLE);
    otherwise a dict with 'slope' g, 'offset' o, 'bond' (in s, s_next) and 'force' (in s),
    each factored by sympy into one fraction (products keep factors like 1 - s^2 accurate).
    """
    m, s, s_next = sp.Symbol("m"), sp.Symbol("s"), sp.Symbol("s_next")
    bond, force = _prefer_tanh(U.subs(y, m)), _prefer_tanh(dphi)
    terms = []
    for expr, var, half in ((bond, m, sp.Rational(1, 2)), (force, y, sp.Integer(1))):
        atoms = sorted((t for t in expr.atoms(sp.tanh) if var in t.free_symbols), key=sp.default_sort_key)
        stripped = expr.subs({t: sp.Dummy() for t in atoms})
        if var in stripped.free_symbols:
            return None  # another function of the variable (or tanh of a non-affine argument inside one)
        for t in atoms:
            ab = _affine(t.args[0], var)
            if ab is None:
                return None
            terms.append((expr is bond, t, ab[0] * half, ab[1]))
    if not any(is_bond for is_bond, *_ in terms) or not any(not is_bond for is_bond, *_ in terms):
        return None  # nothing to share between the bond and the site
    g = terms[0][2]
    for _, _, slope, _ in terms[1:]:
        g = sp.gcd(g, slope)
    g = abs(g)
    multiples = [slope / g for _, _, slope, _ in terms]
    if any(not k.is_Integer or abs(k) > _SHARED_MAX_MULTIPLE for k in multiples):
        return None
    first = next(i for i, term in enumerate(terms) if term[0])
    offset = terms[first][3] / (2 * multiples[first])
    bond_subs, force_subs = {}, {}
    for (is_bond, t, _, b), k in zip(terms, multiples, strict=True):
        k = int(k)
        if is_bond:
            rest = sp.simplify(b - 2 * k * offset)
            value = _tanh_sum(_tanh_multiple(k, s), _tanh_multiple(k, s_next))
            bond_subs[t] = value if rest == 0 else _tanh_sum(value, sp.tanh(rest))
        else:
            rest = sp.simplify(b - k * offset)
            value = _tanh_multiple(k, s)
            force_subs[t] = value if rest == 0 else _tanh_sum(value, sp.tanh(rest))
    return {"slope": g, "offset": offset,
            "bond": sp.factor(sp.cancel(bond.subs(bond_subs))),
            "force": sp.factor(sp.cancel(force.subs(force_subs)))}


def _check_shared_forms(forms: dict, U: sp.Expr, dphi: sp.Expr, y: sp.Symbol) -> None:
    """The shared-tanh forms against the direct ones at 40 digits (an error here is a bug in
    the transformation, never a property of the model): raise if they differ anywhere."""
    m, s, s_next = sp.Symbol("m"), sp.Symbol("s"), sp.Symbol("s_next")
    site = sp.lambdify(y, sp.tanh(forms["slope"] * y + forms["offset"]), "mpmath")
    bond_from = sp.lambdify((s, s_next), forms["bond"], "mpmath")
    force_from = sp.lambdify(s, forms["force"], "mpmath")
    bond, force = sp.lambdify(m, U.subs(y, m), "mpmath"), sp.lambdify(y, dphi, "mpmath")
    with mpmath.workdps(40):
        for a, b in ((0.3, 2.9), (1.7, 2.2), (2.0, 2.0), (4.5, 0.8), (-0.6, 7.0)):
            a, b = mpmath.mpf(a), mpmath.mpf(b)
            err = max(abs(bond_from(site(a), site(b)) - bond((a + b) / 2)), abs(force_from(site(a)) - force(a)))
            if err > mpmath.mpf(10) ** -30:
                raise AssertionError(f"shared-tanh forms differ from the direct ones by {err} at ({a}, {b})")


def render_granular_module(der: GranularDerivation) -> str:
    """The text of ``generated/NAME.py`` for a verified granular derivation."""
    m = der.model
    y, h, t = sp.Symbol("y"), sp.Symbol("h"), sp.Symbol("T")
    U, phi = der.U.subs(H, y), der.phi.subs(H, y)
    zeta = sp.nsimplify(der.zeta)
    njit = "@njit(cache=True, error_model='numpy')"
    functions = {"U": der.U, "phi": der.phi}
    lines = _header(m, "granular", [
        "h_n'' = zeta [U((h_{n+1} + h_n)/2) - U((h_n + h_{n-1})/2) - h_n']",
        "        + T [phi'(h_{n+1}) + phi'(h_{n-1}) - 2 phi'(h_n)] + f_n(t)   (eq. 1d_powder, paper-notes item 7):",
    ], functions)
    lines += _model_block(m, "granular", functions, is_paper_granular_model(m), "eq. (4.1) with zeta = 2")
    lines += _constants_block(GRANULAR_CONSTANTS, der.constants)
    forms = shared_tanh_forms(U, sp.diff(phi, y), y)
    if forms is not None:
        _check_shared_forms(forms, U, sp.diff(phi, y), y)
    lines += ["# True when U~ and phi' share one tanh per site (derive.emit.shared_tanh_forms): the noisy",
              "# stepper then evaluates site_tanh once per particle and bond_from / force_from from it",
              f"SHARED_TANH = {forms is not None}", ""]
    lines += _dispersion_block(der.dispersion, "(zeta, T_c, h_c)")
    lines += _constants_30_block(GRANULAR_CONSTANTS, der.constants)
    lines.append("")
    lines += _verification_block(der.verification)
    body = "\n".join(lines) + "\n"
    u1 = sp.diff(der.U, H).subs(H, h)
    phi2 = sp.diff(der.phi, H, 2).subs(H, h)
    funcs = [
        _kernel("U", [y], [_prefer_tanh(U)], "Optimal velocity U~ of eq. (1d_powder).", njit),
        _kernel("phi", [y], [_prefer_tanh(phi)], "Soft-core potential phi.", njit),
        _kernel("dphi", [y], [sp.diff(phi, y)], "phi'(y) as sympy writes it (for rhs_reference).", njit),
        _kernel("force", [y], [_prefer_tanh(sp.diff(phi, y))], "phi'(y), the site term of the collision force.", _INLINE_FAST),
        _kernel("bond", [y], [_prefer_tanh(U)], "U~(y) at a bond midpoint, inlined into rhs.", _INLINE_FAST),
        _kernel("neutral_curve", [h], [_prefer_tanh(u1**2 / phi2)], "T_n(h) = U~'(h)^2 / phi''(h) (section 4).", njit),
        _kernel("linear_coefficients", [h, t], [_prefer_tanh(u1), _prefer_tanh(2 * t * phi2 / zeta)],
                "(c0, D) = (U~'(h), 2 T phi''(h) / zeta): eq. (sigmapm) with a = zeta.", njit),
    ]
    if forms is not None:
        s, s_next = sp.Symbol("s"), sp.Symbol("s_next")
        arg = forms["slope"] * y + forms["offset"]
        funcs += [
            _kernel("site_tanh", [y], [sp.tanh(arg)], f"s = tanh({arg}): the one tanh per site of the shared-tanh path.",
                    _INLINE_FAST),
            _kernel("bond_from", [s, s_next], [forms["bond"]],
                    "U~((y + y_next)/2) from s = site_tanh(y), s_next = site_tanh(y_next) (exact addition formulas).",
                    _INLINE_FAST),
            _kernel("force_from", [s], [forms["force"]], "phi'(y) from s = site_tanh(y) (exact multiple-angle formulas).",
                    _INLINE_FAST),
        ]
    body += _tanh_source() + "\n\n" + "\n\n".join(funcs)
    body += _GRANULAR_TEMPLATE
    return body


_TRAFFIC_TEMPLATE = '''
@njit(cache=True)
def growth_rate(theta, a, h):
    """sigma_+(theta) of eq. (sigmapm) at drag a and headway h (theta = q h per car)."""
    c0, d_h = linear_coefficients(h)
    disc = a * a / 4 - a * d_h * (1 - math.cos(theta)) + 1j * a * c0 * math.sin(theta)
    return -a / 2 + cmath.sqrt(disc)


@njit(cache=True)
def coexistence_curve(h):
    """a = a_c (1 - (h - h_c)^2 / A^2), eq. (coex)."""
    x = (h - H_C) / AMPLITUDE
    return A_C * (1.0 - x * x)


@njit(cache=True)
def kink_profile(z, z_plus, z_minus):
    """R(z) = tanh(theta+ (z - z+)) - 1 + tanh(theta- (z - z-)), eq. (zero-pbc)."""
    return math.tanh(THETA_PLUS * (z - z_plus)) - 1.0 + math.tanh(THETA_MINUS * (z - z_minus))


@njit(cache=True)
def kink_headway(n, eps, n_plus, n_minus):
    """Headway of car n in the steady kink-antikink state, eq. (scaling) with gamma = gamma*.

    r_n = eps A R(z), z = eps sqrt(6 gamma*) n; the kink sits at car n_plus, the antikink at
    n_minus (in the co-moving frame; on a ring of N cars n_minus - n_plus = N/2).
    """
    xi = eps * math.sqrt(6.0 * GAMMA_STAR)
    return H_C + eps * AMPLITUDE * kink_profile(xi * n, xi * n_plus, xi * n_minus)


@njit(cache=True)
def jam_velocity(eps):
    """Backward speed of the jam in cars per unit time: c0 (1 - eps^2 gamma*) (eq. scaling, note 3)."""
    return C0 * (1.0 - eps * eps * GAMMA_STAR)


@njit(cache=True, fastmath=FAST, error_model="numpy")
def rhs(r, v, dr, dv, a, h):
    """Right-hand side of eq. (rOV2) in place: dr = v, dv = a [U_{n+1} V_n - U_n V_{n-1} - v].

    r are the headway deviations from the mean h on a ring. Three passes, each a plain loop
    that LLVM vectorises (tanh through SVML where numba has it): U and V of every headway
    (one `site` call per car: dr holds U, dv holds V), then G_n = U_n V_{n-1} in place
    (descending), then the differences G_{n+1} - G_n (ascending). No allocation.
    """
    n_cars = r.shape[0]
    for n in range(n_cars):
        dr[n], dv[n] = site(h + r[n])
    v_last = dv[n_cars - 1]
    for n in range(n_cars - 1, 0, -1):
        dv[n] = dr[n] * dv[n - 1]
    dv[0] = dr[0] * v_last
    g_first = dv[0]
    for n in range(n_cars - 1):
        dv[n] = a * (dv[n + 1] - dv[n] - v[n])
    dv[n_cars - 1] = a * (g_first - dv[n_cars - 1] - v[n_cars - 1])
    for n in range(n_cars):
        dr[n] = v[n]


def rhs_reference(r, v, dr, dv, a, h):
    """Slow, plain-Python statement of eq. (rOV2), for testing `rhs`."""
    n_cars = len(r)
    for n in range(n_cars):
        ahead, behind = (n + 1) % n_cars, (n - 1) % n_cars
        u_ahead = U.py_func(h + r[ahead])
        flow_in = u_ahead * V.py_func(h + r[n])
        flow_out = U.py_func(h + r[n]) * V.py_func(h + r[behind])
        dv[n] = a * (flow_in - flow_out - v[n])
        dr[n] = v[n]
'''


_GRANULAR_TEMPLATE = '''
@njit(cache=True)
def growth_rate(theta, T, h):
    """sigma_+(theta) of eq. (1d_powder) linearised at headway h and temperature T (theta = q h)."""
    c0, d = linear_coefficients(h, T)
    disc = ZETA * ZETA / 4 - ZETA * d * (1 - math.cos(theta)) + 1j * ZETA * c0 * math.sin(theta)
    return -ZETA / 2 + cmath.sqrt(disc)


def scaled_variables(mu, noise_intensity=0.0):
    """The variables of eq. (4) at T = T_c (1 - mu), mu < 0 (weakly stable side), as derived.

    z = z_scale (n + c0 t), tau = tau_scale t, eps; xi = f / (zeta tau_scale) is the scaled
    noise, and a white noise <f_n(t) f_m(t')> = noise_intensity delta_nm delta(t - t') gives
    <xi xi> = D_xi delta(z - z') delta(tau - tau'). See the report for the printed forms.
    """
    if not mu < 0:
        raise ValueError(f"scaled_variables: eq. (4) holds on the weakly stable side, mu < 0; got mu = {mu}")
    nu = -mu
    z_scale, tau_scale = Z_COEFF * math.sqrt(nu), TAU_COEFF * nu**1.5
    return {"eps": EPS_COEFF * math.sqrt(nu), "z_scale": z_scale, "tau_scale": tau_scale,
            "xi_factor": 1.0 / (ZETA * tau_scale), "D_xi": noise_intensity * z_scale / (ZETA**2 * tau_scale)}


@njit(cache=True, fastmath=FAST, error_model="numpy")
def rhs(h, v, noise, dh, dv, zeta, T):
    """Right-hand side of eq. (1d_powder) in place; returns the mean of U~ over the bonds.

    dh = v, dv = zeta [U~(m_n) - U~(m_{n-1}) - v_n] + T [phi'(h_{n+1}) + phi'(h_{n-1}) - 2 phi'(h_n)]
    + noise_n with m_n = (h_n + h_{n+1})/2 on a ring. Four plain loops that LLVM vectorises:
    U~ at the bonds into dh and phi' at the sites into dv; the bond flux
    G_n = zeta U~(m_n) + T (phi'_{n+1} - phi'_n) into dv (ascending, reads ahead); the
    differences G_n - G_{n-1} (descending, reads behind); dh = v. The returned mean U~ drives
    the centre of mass: V_cm' = zeta (mean U~ - V_cm) (the phi terms cancel on a ring).
    """
    n = h.shape[0]
    for i in range(n - 1):
        dh[i] = bond(0.5 * (h[i] + h[i + 1]))
        dv[i] = force(h[i])
    dh[n - 1] = bond(0.5 * (h[n - 1] + h[0]))
    dv[n - 1] = force(h[n - 1])
    drive = 0.0
    for i in range(n):
        drive += dh[i]
    p_first = dv[0]
    for i in range(n - 1):
        dv[i] = zeta * dh[i] + T * (dv[i + 1] - dv[i])
    dv[n - 1] = zeta * dh[n - 1] + T * (p_first - dv[n - 1])
    g_last = dv[n - 1]
    for i in range(n - 1, 0, -1):
        dv[i] = dv[i] - dv[i - 1] - zeta * v[i] + noise[i]
    dv[0] = dv[0] - g_last - zeta * v[0] + noise[0]
    for i in range(n):
        dh[i] = v[i]
    return drive / n


def rhs_reference(h, v, noise, dh, dv, zeta, T):
    """Slow, plain-Python statement of eq. (1d_powder), for testing `rhs`; returns the mean U~."""
    n = len(h)
    total = 0.0
    for i in range(n):
        ahead, behind = (i + 1) % n, (i - 1) % n
        u_out = U.py_func(0.5 * (h[i] + h[ahead]))
        u_in = U.py_func(0.5 * (h[behind] + h[i]))
        collision = dphi.py_func(h[ahead]) + dphi.py_func(h[behind]) - 2 * dphi.py_func(h[i])
        dv[i] = zeta * (u_out - u_in - v[i]) + T * collision + noise[i]
        dh[i] = v[i]
        total += u_out
    return total / n
'''


def drift_view(text: str) -> str:
    """The part of a generated module that must not change between runs: all but the
    version line and the VERIFICATION block (residuals are measured, not derived)."""
    text = re.sub(rf"^{re.escape(_VERSION_PREFIX)}.*$", "", text, flags=re.M)
    start, end = text.find(VERIFICATION_BEGIN), text.find(VERIFICATION_END)
    if start >= 0 and end > start:
        text = text[:start] + text[end + len(VERIFICATION_END):]
    return text


def write_atomically(files: dict[Path, str]) -> None:
    """Write several files so that each is either its old or its complete new content."""
    staged = []
    try:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            staged.append((tmp, path))
        for tmp, path in staged:
            os.replace(tmp, path)
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)

