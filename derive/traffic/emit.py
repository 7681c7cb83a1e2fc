"""Code generation for the traffic family: a verified derivation becomes ``generated/NAME.py``.

The module holds the constants (doubles plus 30-digit strings), C_MN, DISPERSION, the
VERIFICATION record and numba functions. The lattice right-hand side is one per-site kernel
(U and V of one headway, their common subexpressions shared by sympy's cse) applied by a
fixed loop, so compile time does not depend on N (DESIGN.md, lessons from JiTCODE and PyDy).
The kernels common to every traffic model are kept in ``kernels.py.in`` beside this file.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from ..codegen.module import (
    as_double,
    constants_30_block,
    constants_block,
    dispersion_block,
    header,
    model_block,
    num,
    verification_block,
)
from ..codegen.printer import INLINE_FAST, NJIT, kernel
from ..codegen.tanh import tanh_source
from ..core.pieces import piecewise_form
from ..model import H
from .derivation import TrafficDerivation
from .paper import is_paper_model

KERNELS = (Path(__file__).parent / "kernels.py.in").read_text(encoding="utf-8")

#: Constants exported for the traffic family, in this order (DESIGN.md contract).
TRAFFIC_CONSTANTS = (
    "H_C", "A_C", "C0", "HIROTA", "UV3", "UV4", "BETA", "ETA", "RHO23", "RHO32", "RHO41",
    "THETA_PLUS", "THETA_MINUS", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "ALPHA",
    "AMPLITUDE_FACTOR", "AMPLITUDE", "RELAX_C", "RELAX_WIDTH",
    "I0_PLUS", "I1_PLUS", "I2_PLUS", "I0_MINUS", "I1_MINUS", "I2_MINUS",
)  # fmt: skip


def render_module(der: TrafficDerivation, verification: dict[str, dict]) -> str:
    """The text of ``generated/NAME.py`` for a verified traffic derivation."""
    m = der.model
    y = sp.Symbol("y")
    u_h, v_h = piecewise_form(der.U), piecewise_form(der.V)  # clipping included; derivatives piece by piece
    U, V = u_h.subs(H, y), v_h.subs(H, y)
    c0_h = sp.diff(u_h * v_h, H)
    d_h = sp.diff(u_h, H) * v_h - u_h * sp.diff(v_h, H)
    njit = NJIT
    functions = {"U": der.U, "V": der.V}
    lines = header(m, "traffic", ["x_n'' = a [U(x_{n+1} - x_n) V(x_n - x_{n-1}) - x_n'], in headway form (eq. rOV2):"],
                    functions)
    lines += model_block(m, "traffic", functions, is_paper_model(m), "eq. (back) with f0 = 1/(1 + tanh 2)")
    lines += constants_block(TRAFFIC_CONSTANTS, der.constants)
    lines.append("# C_mn of eq. (N[r]): N[r]/a = sum s^n C_mn d_x^n r^m + remainders (s = lattice spacing)")
    lines.append("C_MN = {")
    for key, val in sorted(der.c_mn.items()):
        lines.append(f"    {key}: {as_double(val)},")
    lines.append("}")
    lines.append("N_REMAINDERS = {")
    for key, poly in sorted(der.remainders.items()):
        text = str(poly.evalf(17)).replace("r1", "r'").replace("r2", "r''").replace("r3", "r'''")
        lines.append(f"    {key}: {text!r},")
    lines.append("}")
    lines.append("")
    lines += dispersion_block(der.dispersion, "(a_c, h_c)")
    lines += constants_30_block(TRAFFIC_CONSTANTS, der.constants)
    lines.append("C_MN_30 = {")
    for key, val in sorted(der.c_mn.items()):
        lines.append(f"    {key}: {num(val)!r},")
    lines.append("}")
    lines.append("")
    lines += verification_block(verification)
    body = "\n".join(lines) + "\n"

    h = sp.Symbol("h")
    funcs = [
        kernel("U", [y], [U], "Optimal velocity U of the headway ahead.", njit),
        kernel("V", [y], [V], "Factor V of the headway behind (V = 1: the OV model).", njit),
        kernel("site", [y], [U, V], "U(y) and V(y) with their common subexpressions shared.", INLINE_FAST),
        kernel("site_slopes", [y], [sp.diff(U, y), sp.diff(V, y)], "U'(y) and V'(y) (for Newton solvers).", njit),
        kernel("neutral_curve", [h], [(2 * c0_h**2 / d_h).subs(H, h)],
                "a_n(h) = 2 (UV)'^2 / D_h[U, V], eq. (neutral).", njit),
        kernel("linear_coefficients", [h], [c0_h.subs(H, h), d_h.subs(H, h)],
                "(c0, D_h) = ((UV)', U'V - UV') at headway h.", njit),
    ]
    body += tanh_source() + "\n\n" + "\n\n".join(funcs)
    body += "\n" + KERNELS
    return body
