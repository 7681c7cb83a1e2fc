"""The emitted ``_tanh``: a vectorisable tanh for numba loops (3.5 ulp).

The coefficients come from :mod:`derive.codegen.tanh_fit` (a test re-runs the fit).
"""

from __future__ import annotations

import mpmath

from . import templates

#: Coefficients of tanh(w) ~ w P(w^2)/Q(w^2) on |w| <= ln2/4, constant terms first: the (2,2)
#: minimax rational in relative error (4.9e-18), computed by derive/codegen/tanh_fit.py (whose fit()
#: the tests re-run against these literals); its P(0) = 1 - 4.9e-18 is 1 in double.
_TANH_P = ("1", "0.1110990569848395724385146", "0.001057398053451855068111187")
_TANH_Q = ("1", "0.4444323903181648107757657", "0.01586819482833336111475875")
#: Beyond |x| = 22 tanh rounds to +-1 (1 - tanh 22 = 1.6e-19), and the clamp keeps 2^k finite.
_TANH_CLAMP = 22.0
_ROUNDER = 1.5 * 2.0**52  # t = a c + 1.5 2^52 rounds a c to an integer k held in t's low mantissa bits


def tanh_source() -> str:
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
    return templates.render("codegen/tanh.py.in", clamp=repr(_TANH_CLAMP), two_over_ln2=repr(two_over_ln2),
                            rounder=repr(_ROUNDER), half_ln2=repr(half_ln2), p=p, q=q, half_exponent=half_exponent)
