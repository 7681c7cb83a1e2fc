"""The paper's printed constants (section 3), computed by the pipeline for models/gov_paper.py.

Tolerance: half a unit in the last digit the paper prints. The expected values are the
paper's, written here; the pipeline computes its own.
"""

from __future__ import annotations

import mpmath
import pytest
import sympy as sp


def assert_printed(value, printed: str) -> None:
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    tol = 0.5 * 10.0 ** (-decimals)
    assert abs(float(value) - float(printed)) <= tol, f"{float(value)!r} does not round to the printed {printed}"


PRINTED = [
    ("H_C", "1.65343"),
    ("A_C", "1.63866"),
    ("C0", "1.20689"),
    ("BETA", "0.902037"),
    ("AMPLITUDE_FACTOR", "2.25"),
    ("RHO23", "-1.5"),
    ("RHO41", "-0.25"),
    ("THETA_PLUS", "1.2897187"),
    ("THETA_MINUS", "-0.3876814"),
    ("GAMMA_STAR", "0.574189"),
    ("AMPLITUDE", "1.13663"),
]


@pytest.mark.parametrize(("name", "printed"), PRINTED)
def test_printed_constant(derivations, name, printed):
    assert_printed(derivations["gov_paper"].constants[name], printed)


def test_theta_minus_text_typo(derivations):
    """The text prints -0.387814; the formula (and the Fig. 2 caption) give -0.3876814."""
    theta = float(derivations["gov_paper"].constants["THETA_MINUS"])
    assert abs(theta - (-0.387814)) > 1e-4
    assert_printed(theta, "-0.3876814")


def test_relations_between_printed_constants(derivations):
    c = derivations["gov_paper"].constants
    assert abs(c["RHO32"] + c["BETA"]) < 1e-30  # rho32 = -beta
    assert abs(c["ETA"] - 1 / (4 * c["BETA"])) < 1e-30  # eta = 1/(4 beta)
    assert abs(c["AMPLITUDE"] - mpmath.mpf(3) / 2 * mpmath.sqrt(c["GAMMA_STAR"])) < 1e-30  # A = (3/2) sqrt(gamma*)


def test_closed_forms_of_the_paper(derivations):
    """eq. (cp) and the values after eq. (M), exactly."""
    closed = derivations["gov_paper"].closed_forms
    f0 = 1 / (1 + sp.tanh(2))
    expected = {
        "H_C": 2 - sp.atanh(sp.Rational(1, 3)),
        "A_C": sp.Rational(512, 81) * f0**2,
        "C0": 2**6 * f0 / 3**3,
        "BETA": 3 * sp.sqrt(3) / (8 * sp.sqrt(2) * f0),
        "AMPLITUDE_FACTOR": sp.Rational(9, 4),
        "RHO23": sp.Rational(-3, 2),
        "RHO41": sp.Rational(-1, 4),
    }
    for name, value in expected.items():
        assert sp.simplify(closed[name] - value) == 0, name
    assert sp.simplify(closed["RHO32"] + closed["BETA"]) == 0
    assert sp.simplify(closed["ETA"] - 1 / (4 * closed["BETA"])) == 0


def beta_by_definition(U, V, h_guess: float) -> mpmath.mpf:
    """beta = 3 D_h[U, V]' / (2 sqrt(c0 |(UV)'''|)) at h_c, where (UV)''(h_c) = 0 (the definition printed after eq. M),
    from mpmath.diff of the model's own functions (sympy expressions of H): independent of the derivation's algebra."""
    from derive.model import H

    u, v = sp.lambdify(H, U, "mpmath"), sp.lambdify(H, V, "mpmath")

    def uv(x):
        return u(x) * v(x)

    def hirota(x):
        return mpmath.diff(u, x) * v(x) - u(x) * mpmath.diff(v, x)

    h_c = mpmath.findroot(lambda x: mpmath.diff(uv, x, 2), mpmath.mpf(h_guess))
    return 3 * mpmath.diff(hirota, h_c) / (2 * mpmath.sqrt(mpmath.diff(uv, h_c) * abs(mpmath.diff(uv, h_c, 3))))


def test_paper_gamma_star_formula_value(derivations):
    """eq. (result) at the paper's closed-form beta = 3 sqrt3 / (8 sqrt2 f0) (after eq. M) is the derived gamma*, which
    comes from the general kink-antikink selection, not from eq. (result); both round to the printed 0.574189."""
    f0 = 1 / (1 + mpmath.tanh(2))
    beta = 3 * mpmath.sqrt(3) / (8 * mpmath.sqrt(2) * f0)
    der = derivations["gov_paper"]
    assert abs(beta_by_definition(der.U, der.V, 1.6) - beta) < 1e-25
    result = 3 * (12 * beta**2 + 25) / (61 * beta**2 + 132)
    assert_printed(result, "0.574189")
    assert abs(der.constants["GAMMA_STAR"] - result) < 1e-25
