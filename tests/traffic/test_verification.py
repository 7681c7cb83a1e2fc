"""The VERIFICATION record: every constant has an independent check, and a wrong value fails."""

from __future__ import annotations

import dataclasses

import mpmath
import pytest

from derive.errors import VerificationError
from derive.traffic import verify as verify_traffic
from tests.conftest import MODELS


@pytest.mark.parametrize("name", MODELS)
def test_every_check_passes(verifications, name):
    record = verifications[name]
    assert len(record) >= 30
    for check, entry in record.items():
        assert entry["residual"] <= entry["tolerance"], check


def test_every_emitted_constant_is_checked(verifications):
    record = verifications["gov_paper"]
    for name in ("H_C", "A_C", "C0", "BETA", "ETA", "RHO23", "RHO32", "RHO41", "THETA_PLUS", "THETA_MINUS",
                 "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "AMPLITUDE", "I0_PLUS", "I2_MINUS"):
        assert any(check.startswith(name) for check in record), name
    assert any(check.startswith("C_mn") for check in record)
    assert any(check.startswith("dispersion") for check in record)
    assert any(check.startswith("neutral curve") for check in record)


@pytest.mark.parametrize(("name", "factor"), [("GAMMA_STAR", "1.000001"), ("BETA", "1.0000001"), ("I1_PLUS", "1.001")])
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
