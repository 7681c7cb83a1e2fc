"""The VERIFICATION record: every independent check's residual, tolerance and method.

A check is recorded with :func:`record`; :func:`accept` stores the record on the derivation,
or raises :class:`~derive.errors.VerificationError` naming every check whose residual is
above its tolerance (then nothing is written).
"""

from __future__ import annotations

import mpmath

from ..errors import VerificationError


def record(out: dict, name: str, residual, tolerance: float, method: str, floor: float = 0.0) -> None:
    """Add one check to a VERIFICATION record.

    The residual is kept to 3 significant digits, so that the record is a function of the
    model and not of the machine's last bits. A check computed in double precision passes its
    rounding floor (e.g. 1e-12): a residual below it is recorded as the floor with
    ``bound: True`` (residual <= floor), since digits below the floor vary between BLAS builds.
    """
    value = float(residual)
    entry = {"residual": float(f"{value:.3g}"), "tolerance": tolerance, "method": method}
    if value < floor:
        entry = {**entry, "residual": floor, "bound": True}
    out[name] = entry


def rel(x, y):
    """|x - y| / |y| (|y| floored at 1e-30)."""
    return abs(x - y) / max(abs(y), mpmath.mpf(10) ** (-30))


def accept(der, out: dict[str, dict]) -> dict[str, dict]:
    """The record, or VerificationError naming every check whose residual exceeds its tolerance."""
    failed = {k: v for k, v in out.items() if not v["residual"] <= v["tolerance"]}
    if failed:
        lines = "; ".join(f"{k}: residual {v['residual']:.3g} > {v['tolerance']:.3g}" for k, v in failed.items())
        raise VerificationError(f"{der.model.source}: independent checks failed: {lines}")
    return out
