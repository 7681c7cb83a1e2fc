"""Independent numerical checks of a granular derivation: its VERIFICATION record.

None reuses the symbolic algebra it checks: the constants from mpmath.diff of U~ and phi
themselves; the linear theory against the eigenvalues of the linearised ring lattice (the
checks shared with the traffic family, :mod:`derive.core.lattice`); eq. (4) against the
exact eq. (sigmapm).
"""

from __future__ import annotations

import mpmath
import sympy as sp

from ..core.checks import accept, record, record_identities, rel
from ..core.lattice import Lattice, bloch_growth_rate, check_lattice_spectrum, exact_sigma_plus
from ..core.precision import WORKING_DPS
from ..model import H
from .derivation import GranularDerivation


def _granular_lattice(der: GranularDerivation) -> Lattice:
    from ..core import linear

    u, phi = sp.lambdify(H, der.U, "mpmath"), sp.lambdify(H, der.phi, "mpmath")
    zeta = der.constants["ZETA"]

    def c0(h):
        return mpmath.diff(u, h)

    def phi2(h):
        return mpmath.diff(phi, h, 2)

    def coefficients(t, h):
        half, stiff = zeta * c0(h) / 2, t * phi2(h)
        return half + stiff, half - stiff, zeta

    def neutral(h):
        c, p = c0(h), phi2(h)
        return c**2 / p if c > 0 and p > 0 else None

    return Lattice("T", "T_C", coefficients, c0, neutral,
                    lambda t, h: {linear.a: zeta, linear.c0: c0(h), linear.D: 2 * t * phi2(h) / zeta})


def verify_granular(der: GranularDerivation) -> dict[str, dict]:
    """The granular family's checks; return the VERIFICATION record or raise VerificationError."""
    out: dict[str, dict] = {}
    c = der.constants
    with mpmath.workdps(WORKING_DPS):
        label = der.critical.label
        record(out, f"H_C: |{label}(h_c)| by mpmath.diff", der.critical.residual, 1e-25,
                "numerical second derivative of U at h_c")
        hc = der.critical.closed_form
        if hc is not None:
            record(out, "H_C: closed form vs numeric root", rel(mpmath.mpf(str(sp.N(hc, WORKING_DPS))), c["H_C"]),
                    1e-30, "closed form evaluated to 40 digits against the bracketed root")
        u, phi = sp.lambdify(H, der.U, "mpmath"), sp.lambdify(H, der.phi, "mpmath")
        h0 = c["H_C"]
        c0, phi2 = mpmath.diff(u, h0), mpmath.diff(phi, h0, 2)
        for name, value in (("C0", c0), ("PHI2", phi2), ("T_C", c0**2 / phi2), ("U3", mpmath.diff(u, h0, 3))):
            record(out, f"{name}: from mpmath.diff derivatives", rel(c[name], value), 1e-20,
                    "numerically differentiated U and phi at h_c")
        record(out, "D_C: 2 T_c phi''/zeta from mpmath.diff derivatives", rel(c["D_C"], 2 * (c0**2 / phi2) * phi2 / c["ZETA"]),
               1e-20, "numerically differentiated U and phi at h_c")
        record(out, "ZETA: the model's drag", rel(c["ZETA"], mpmath.mpf(sp.N(der.zeta, WORKING_DPS))), 1e-30,
               "the number the model file defines, read back")
        lattice = _granular_lattice(der)
        check_lattice_spectrum(lattice, der.generic.dispersion, c["T_C"], h0, der.critical.offset(1 / 3), out)
        _check_kappas(der, lattice, out)
        _check_reduced_equation(der, out)
        record_identities(out, der.generic.checks)
    return accept(der, out)


def _check_kappas(der: GranularDerivation, lattice: Lattice, out: dict) -> None:
    """KAPPA2..4 against the Taylor coefficients of the ring matrix's Bloch eigenvalue near T_c:
    k2 = KAPPA2 mu exactly (from T = T_c and T_c (1 - 1/10)), k3 = i KAPPA3, k4 = KAPPA4 at T_c."""
    c = der.constants
    at_c = mpmath.taylor(lambda th: bloch_growth_rate(lattice, c["T_C"], c["H_C"], th), 0, 4)
    mu = mpmath.mpf(1) / 10
    off = mpmath.taylor(lambda th: bloch_growth_rate(lattice, c["T_C"] * (1 - mu), c["H_C"], th), 0, 2)
    scale = c["C0"] ** 2 / c["ZETA"]
    for name, value in (("KAPPA2", (off[2] - at_c[2]).real / mu), ("KAPPA3", at_c[3].imag), ("KAPPA4", at_c[4].real)):
        record(out, f"{name}: from the ring matrix's Bloch eigenvalue near T_c", abs(c[name] - value) / max(abs(value), scale),
               1e-25, "mpmath.taylor of the slow eigenvalue on a Fourier mode at T_c and 0.9 T_c (40 digits)")


def _check_reduced_equation(der: GranularDerivation, out: dict) -> None:
    """Eq. (4) against the exact eq. (sigmapm) at T = T_c (1 + nu): the scaled growth rate
    lambda_k = (sigma_+(theta = b k) - i c0 theta)/s must approach -i k^3 - eps k^2 (1 + k^2)
    (e^{+ikz} convention; the paper's e^{-ikz} flips the sign of i k^3) with an error O(nu)."""
    c = der.constants
    zeta, c0, d_c = c["ZETA"], c["C0"], c["D_C"]

    def worst(nu):
        b, s, eps = c["Z_COEFF"] * mpmath.sqrt(nu), c["TAU_COEFF"] * nu**1.5, c["EPS_COEFF"] * mpmath.sqrt(nu)
        err = mpmath.mpf(0)
        residue = mpmath.mpf(0)
        for k in (mpmath.mpf("0.5"), mpmath.mpf(1), mpmath.mpf(2)):
            th = b * k
            sig = exact_sigma_plus(zeta, c0, d_c * (1 + nu), th)
            lam = (sig - 1j * c0 * th) / s
            err = max(err, abs(lam.imag + k**3) / k**3, abs(lam.real + eps * k**2 * (1 + k**2)) / (eps * k**2 * (1 + k**2)))
            residue = max(residue, abs(zeta / (2 * sig + zeta) - 1))
        return err, residue

    e1, r1 = worst(mpmath.mpf(10) ** -8)
    e2, _ = worst(mpmath.mpf(10) ** -8 / 4)
    record(out, "eq. (4): scaled exact sigma_+ vs -i k^3 - eps k^2 (1 + k^2) at mu = -1e-8", e1, 1e-4,
           "exact eq. (sigmapm) in mpmath at theta = b k, k = 1/2, 1, 2; relative error of real and imaginary parts",
           backs=("EPS_COEFF", "Z_COEFF", "TAU_COEFF"))
    record(out, "eq. (4): the error is O(mu) (order from mu = -1e-8 and -2.5e-9; expect 1)", abs(mpmath.log(e1 / e2, 4) - 1), 0.1,
            "ratio of the relative errors at two mu")
    record(out, "eq. (4): slow-branch residue 1/(sigma_+ - sigma_-) vs 1/zeta (noise factor) at mu = -1e-8", r1, 1e-2,
           "zeta/(2 sigma_+ + zeta) - 1 at theta = b k: the noise enters the slow mode as f/zeta to O(sqrt(-mu))",
           backs=("scaled_variables",))
