"""Stand-ins for generated law modules (the contract of notes/helper_common.md), for the lattice tests.

A generated law module (``python -m derive models/idm.py``) is numba code written by derive; these
fixtures build the same names from a sympy law with plain Python (lambdify, scipy brentq), so that the
runtime's law analysis can be tested on a module that follows the contract. :func:`stamp` writes one as a
file with derive's header and a valid content hash, so :func:`runtime.core.loader.load_generated` (and an
engine worker, which loads by path) accepts it. The kernels acceleration and acceleration_slopes are
compiled with numba, as derive's are, so the law stepper runs them too. The kink constants of the
paper's law are those of generated/gov_paper.py, which the contract says the law's derivation reproduces to 1e-12.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import sympy as sp
from scipy.optimize import brentq, minimize_scalar

ROOT = Path(__file__).resolve().parents[2]
h, dv, v, h_back = sp.symbols("h dv v h_back", real=True)


def idm_law():
    """The IDM with the Wilson & Ward (2011) Table 1 values (SI units), control a."""
    a, b, v0, T, s0, ell = sp.symbols("a b v0 T s0 l", positive=True)
    s_star = s0 + v * T - v * dv / (2 * sp.sqrt(a * b))
    F = a * (1 - (v / v0) ** 4 - (s_star / (h - ell)) ** 2)
    return {"name": "idm_fixture", "F": F, "parameters": {a: 0.73, b: 1.67, v0: 33.3, T: 1.6, s0: 2.0, ell: 5.0},
            "control": a, "h_min": 5.0, "h_range": (6.0, 150.0), "v_max": ("v0", 1.0)}


def paper_law():
    """The paper's model, eq. (rOV2) with f0 = 1/(1 + tanh 2), written as F = a (U(h) V(h_back) - v)."""
    a = sp.symbols("a", positive=True)
    f0 = 1 / (1 + sp.tanh(2))
    U = sp.tanh(h - 2) + sp.tanh(2)
    V = 1 + f0 * (1 - sp.tanh(h_back - 2))
    return {"name": "paper_law_fixture", "F": a * (U * V - v), "parameters": {a: 1.0}, "control": a, "h_min": 0.0,
            "h_range": (0.3, 5.0), "v_max": (None, 8.0), "uv": (U, V.subs(h_back, h))}


LAWS = {"idm": idm_law, "paper": paper_law}


def build(kind: str) -> dict:
    """The module namespace of the law ``kind`` (see the module docstring)."""
    law = LAWS[kind]()
    F, params = law["F"], law["parameters"]
    names = [str(s) for s in params]
    psyms = list(params)
    control = str(law["control"])
    # compiled like derive's kernels (the law stepper calls them from its numba loop)
    from numba import njit

    named = {sym: sp.Symbol(f"p_{sym}", **sym.assumptions0) for sym in psyms}  # p_NAME, as derive names them
    kargs = [h, dv, v, h_back, *named.values()]
    acc = njit(sp.lambdify(kargs, F.subs(named), "math"))
    slopes = njit(sp.lambdify(kargs, tuple(sp.diff(F, x).subs(named) for x in (h, dv, v, h_back)), "math"))
    pargs = ", ".join(f"p_{n}" for n in names)
    ns: dict = {"_acc": acc, "_slopes": slopes, "math": math, "np": np, "brentq": brentq}

    def v_top(p):
        key, scale = law["v_max"]
        return (p[names.index(key)] if key else 1.0) * scale

    ns["_v_top"] = v_top
    src = f'''
acceleration = _acc
acceleration_slopes = _slopes

def equilibrium_speed(h, {pargs}):
    p = ({pargs},)
    if not h > H_MIN:
        return math.nan
    g = lambda u: _acc(h, 0.0, u, h, *p)
    top = _v_top(p)
    if g(0.0) <= 0 or g(top) > 0:
        return math.nan
    return brentq(g, 0.0, top, xtol=1e-15, rtol=1e-15)

def linear_coefficients(h, {pargs}):
    u = equilibrium_speed(h, {pargs})
    return acceleration_slopes(h, 0.0, u, h, {pargs})

def _margin(h, {pargs}):
    return _margin_at(h, equilibrium_speed(h, {pargs}), {pargs})

def _margin_at(h, u, {pargs}):
    # long waves: sigma = a1 (i theta) + a2 (i theta)^2 + ..., unstable iff a2 < 0; scaled to be Wilson & Ward's
    # F_h - F_v^2/2 + F_dv F_v exactly when F_hb = 0
    f_h, f_dv, f_v, f_hb = acceleration_slopes(h, 0.0, u, h, {pargs})
    if not f_h + f_hb > 0:
        return f_h - f_v * f_v / 2 + f_dv * f_v
    a1 = -(f_h + f_hb) / f_v
    return (a1 * a1 - f_dv * a1 - (f_h - f_hb) / 2) * f_v * f_v / (f_h + f_hb)

def string_unstable(h, {pargs}):
    return bool(_margin(h, {pargs}) > 0)

def growth_rate(theta, h, {pargs}):
    f_h, f_dv, f_v, f_hb = linear_coefficients(h, {pargs})
    z = complex(math.cos(theta), math.sin(theta))
    b = f_v + f_dv * (z - 1)
    c = f_h * (z - 1) + f_hb * (1 - 1 / z)
    root = (b * b + 4 * c) ** 0.5
    return max(((b + root) / 2).real, ((b - root) / 2).real)
'''
    exec(src, ns)  # the kernels need p_ names in their signatures
    ns["H_MIN"] = law["h_min"]
    defaults = tuple(float(x) for x in params.values())
    ci = names.index(control)

    # in both fixture laws the control factors out of F at dv = 0 (the uniform flow): V_e does not depend on it,
    # so the scan over the control below solves for V_e once per headway
    assert not sp.simplify(F.subs(dv, 0) / law["control"]).has(law["control"])

    def neutral(hh, *p):
        p = list(p) or list(defaults)
        u = ns["equilibrium_speed"](hh, *p)

        def m(c):
            q = list(p)
            q[ci] = c
            return ns["_margin_at"](hh, u, *q)

        grid = np.geomspace(1e-3, 1e3, 121) * defaults[ci]
        vals = [m(c) for c in grid]
        for i in range(len(grid) - 1):
            if vals[i] > 0 >= vals[i + 1]:
                return brentq(m, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14)
        return math.nan

    ns["neutral_curve"] = _with_params(neutral, names, "neutral_curve")
    lo, hi = law["h_range"]
    grid = np.linspace(lo, hi, 200)
    nc = np.array([neutral(x) for x in grid])
    k = int(np.nanargmax(nc))
    best = minimize_scalar(lambda x: -neutral(x), bounds=(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]),
                           method="bounded", options={"xatol": 1e-10})
    ns.update({
        "MODEL": {"name": law["name"], "family": "law", "source": f"tests/law/law_fixture.py:{kind}",
                  "sha256": hashlib.sha256(str(F).encode()).hexdigest(), "parameters": dict(zip(names, defaults, strict=True)),
                  "control": control, "h_range": law["h_range"], "F": str(F)},
        "PARAMETERS": dict(zip(names, defaults, strict=True)),
        "PARAMETER_RANGES": {},
        "CONTROL": control,
        "FAST": set(),
        "H_C": float(best.x),
        "CONTROL_C": float(-best.fun),
    })
    ns["V_C"] = ns["equilibrium_speed"](ns["H_C"], *defaults)
    if kind == "paper":
        _paper_constants(ns)
    else:
        ns["REDUCTION"] = "none"
        ns["REDUCTION_REASON"] = "test fixture: no reduction derived"
    return {k: x for k, x in ns.items() if not k.startswith("__")}


def _with_params(fn, names, name):
    pargs = ", ".join(f"p_{n}" for n in names)
    ns = {"_fn": fn}
    exec(f"def {name}(h, {pargs}):\n    return _fn(h, {pargs})\n", ns)
    return ns[name]


def _paper_constants(ns: dict) -> None:
    from runtime.core.loader import load_generated

    gp = load_generated(ROOT / "generated" / "gov_paper.py")
    ns["REDUCTION"] = "mKdV"
    for key in ("C0", "BETA", "THETA_PLUS", "THETA_MINUS", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "AMPLITUDE",
                "ALPHA", "RELAX_C", "RELAX_WIDTH"):
        ns[key] = getattr(gp, key)
    for key in ("coexistence_curve", "kink_profile", "kink_headway", "jam_velocity", "relaxation_rate"):
        ns[key] = getattr(gp, key)
    # the contract: CONTROL_C == A_C and H_C == gov_paper's (to the fixture's brentq precision here)
    ns["CONTROL_C"], ns["H_C"] = gp.A_C, gp.H_C


def stamp(folder: Path, kind: str) -> Path:
    """Write the fixture ``kind`` as a file the loader accepts (derive's header, valid content hash)."""
    from runtime.core.loader import CONTENT_BLANK, content_sha256

    name = f"{kind}_law_fixture"
    text = (f"# GENERATED by `python -m derive tests/law/law_fixture.py` (a test fixture of the law contract)\n"
            f"{CONTENT_BLANK}\n"
            "import sys as _sys\n"
            f"_sys.path.insert(0, {str(ROOT)!r})\n"
            "from tests.law.law_fixture import build as _build\n"
            f"globals().update(_build({kind!r}))\n")
    text = text.replace(CONTENT_BLANK, "# content sha256: " + hashlib.sha256(text.encode()).hexdigest())
    assert content_sha256(text) == text.split("content sha256: ")[1][:64]
    path = Path(folder) / f"{name}.py"
    path.write_text(text, encoding="utf-8")
    return path
