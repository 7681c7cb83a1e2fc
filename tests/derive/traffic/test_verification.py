"""The VERIFICATION record: every constant has an independent check, and a wrong value fails."""

from __future__ import annotations

import dataclasses

import mpmath
import pytest

from derive.errors import VerificationError
from derive.traffic import verify as verify_traffic
from tests.conftest import MODELS, ROOT
from tests.tiers import first_in_default


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_every_check_passes(verifications, name):
    record = verifications[name]
    assert len(record) >= 30
    for check, entry in record.items():
        assert entry["residual"] <= entry["tolerance"], check


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_every_emitted_constant_is_backed_by_a_check(verifications, name):
    """Every number of the contract is held against an independent computation (its check's ``backs``)."""
    from derive.core.checks import backing
    from derive.traffic.emit import TRAFFIC_CONSTANTS

    backed = backing(verifications[name], (*TRAFFIC_CONSTANTS, "C_MN", "N_REMAINDERS", "DISPERSION"))
    assert not [constant for constant, checks in backed.items() if not checks]


def test_alpha_is_checked_by_quadrature(derivations, verifications):
    """ALPHA = (w+ + w-)/eta is checked against the solvability integrals; the paper-only form 4 beta (w+ + w-)
    (equal only for the paper's f0, where 1/eta = 4 beta) fails that check for another model."""
    assert any(check.startswith("ALPHA:") for check in verifications["gov_exp_back"])
    der = derivations["gov_exp_back"]
    c = der.constants
    w = sum(abs(t) / (1 + t**2) for t in (c["THETA_PLUS"], c["THETA_MINUS"]))
    wrong = dataclasses.replace(der, constants={**c, "ALPHA": 4 * c["BETA"] * w})
    with pytest.raises(VerificationError, match="ALPHA"):
        verify_traffic(wrong)


def test_a_broken_symbolic_identity_refuses_the_model(derivations, tmp_path, monkeypatch, capsys):
    """With the neutral curve's factor 2 dropped, the dispersion identities are no longer 0: derive exits 3 and
    writes nothing (it used to print the non-zero identity in the report and exit 0)."""
    from derive.cli import main
    from derive.core import linear
    from derive.traffic import derivation

    generic = derivations["ov_bando"].generic
    monkeypatch.setattr(linear, "neutral_curve", lambda: linear.c0**2 / linear.D)
    residuals = linear.paper_dispersion_residuals(generic.dispersion)
    broken = dataclasses.replace(generic, checks={**generic.checks, **{
        f"dispersion q^{j} vs eq. (dispersion)": r for j, r in enumerate(residuals)}})
    monkeypatch.setattr(derivation, "generic_traffic", lambda: broken)
    out = tmp_path / "out"
    assert main([str(ROOT / "models" / "ov_bando.py"), "--out", str(out)]) == 3
    assert "identity: dispersion" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(("name", "factor"), [("GAMMA_STAR", "1.000001"), ("BETA", "1.0000001"), ("I1_PLUS", "1.001"),
                                             # checks computed below 40 digits (at 20, 25, 30) still see errors just above their tolerance
                                             ("GAMMA_PLUS", "1.0000000000001"), ("RELAX_WIDTH", "1.0000000000000000001"),
                                             ("I0_MINUS", "1.00000000000000000001"), ("A_C", "1.00000001")])
def test_a_wrong_constant_fails_verification(derivations, name, factor):
    der = derivations["gov_paper"]
    der = dataclasses.replace(der, constants={**der.constants, name: der.constants[name] * mpmath.mpf(factor)})
    with pytest.raises(VerificationError, match=name):
        verify_traffic(der)


def test_a_wrong_nonlinear_term_fails_verification(derivations):
    from derive.traffic.nonlinear import NonlinearExpansion

    der = derivations["gov_paper"]
    terms = dict(der.generic.nonlinear.terms)
    terms[(3, 2)] = terms[(3, 2)] * 1.01
    wrong = NonlinearExpansion(terms, der.generic.nonlinear.coefficients, der.generic.nonlinear.remainders)
    der = dataclasses.replace(der, generic=dataclasses.replace(der.generic, nonlinear=wrong))
    with pytest.raises(VerificationError, match="C_mn"):
        verify_traffic(der)
