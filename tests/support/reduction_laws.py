"""Laws for the reduction tests: the shipped U, V models written as F = a (U(h) V(h_back) - v), the IDM
(shared/DESIGN.md's example, Wilson & Ward 2011 Table 1) and the FVDM of Jiang, Wu & Zhu 2001 with
Helbing & Tilch's V(h) = V1 + V2 tanh(C1 (h - l) - C2)."""

from __future__ import annotations

from functools import cache, lru_cache

import mpmath
import sympy as sp

from derive.law import kdv
from derive.law.variables import dv, h, h_back, v
from derive.model import load_model
from tests.conftest import ROOT, load_generated

a = sp.Symbol("a", positive=True)
UV_MODELS = ("gov_paper", "ov_bando", "gov_f0_half", "gov_exp_back", "gov_family")


@cache
def uv_law(name: str):
    """(F, parameters other than a (sympy symbol -> default), generated module) of a shipped U, V model."""
    model = load_model(ROOT / "models" / f"{name}.py")
    U, V = model.functions["U"], model.functions["V"]
    symbols = {s.name: s for s in (U + V).free_symbols}
    hs = symbols.pop("h")
    params = {symbols[n]: val for n, val in model.parameters.items()}
    F = a * (U.subs(hs, h) * V.subs(hs, h_back) - v)
    return F, params, load_generated(name)


b, v0, T, s0, length = sp.symbols("b v0 T s0 l", positive=True)
_s_star = s0 + v * T - v * dv / (2 * sp.sqrt(a * b))
IDM = a * (1 - (v / v0) ** 4 - (_s_star / (h - length)) ** 2)
IDM_PARAMS = {a: sp.Rational(73, 100), b: sp.Rational(167, 100), v0: sp.Rational(333, 10), T: sp.Rational(8, 5),
              s0: 2, length: 5}

kappa, lam, V1, V2, C1, C2 = sp.symbols("kappa lambda V1 V2 C1 C2", positive=True)
HT_V = V1 + V2 * sp.tanh(C1 * (h - length) - C2)
FVDM = kappa * (HT_V - v) + lam * dv
FVDM_PARAMS = {kappa: sp.Rational(41, 100), lam: sp.Rational(1, 2), V1: sp.Rational(27, 4), V2: sp.Rational(791, 100),
               C1: sp.Rational(13, 100), C2: sp.Rational(157, 100), length: 5}
#: the inflection of V (C1 (h - l) = C2) and kappa_n = 2 (V' - lambda) there (Wilson & Ward's criterion)
FVDM_H_C = 5 + sp.Rational(157, 13)
FVDM_KAPPA_C = 2 * (sp.Rational(791, 100) * sp.Rational(13, 100) - sp.Rational(1, 2))


@lru_cache(maxsize=1)
def idm_critical() -> tuple:
    """(h_c, a_c, v_c, params at a_c): the maximum of the IDM's neutral curve a_n(h) (scipy's bounded Brent on a
    30-digit neutral value; the reduction only needs h_c to a few digits, V_e'' being far from 0 there)."""
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda x: -float(kdv.neutral_value(IDM, IDM_PARAMS, x, control=a)), bounds=(15, 35),
                          method="bounded", options={"xatol": 1e-7})
    h_c = mpmath.mpf(res.x)
    a_c, v_c, at = kdv.neutral_point(IDM, IDM_PARAMS, h_c, control=a)
    return h_c, a_c, v_c, at
