"""Markdown pieces shared by both families' derivation reports (``generated/NAME.md``)."""

from __future__ import annotations

import mpmath
import sympy as sp


def n(x, digits: int = 15) -> str:
    """A number to the given significant digits."""
    return mpmath.nstr(x, digits)


def verification_table(section: str, verification: dict[str, dict]) -> list[str]:
    """The independent numerical checks: name, residual, tolerance, method."""
    rows = [f"## {section}. Independent numerical checks (VERIFICATION)\n", "| check | residual | tolerance | method |\n|---|---|---|---|"]
    rows += [f"| {name} | {rec['residual']:.3g} | {rec['tolerance']:.0e} | {rec['method']} |" for name, rec in verification.items()]
    return [*rows, ""]


def candidates_table(candidates) -> list[str]:
    """The roots of c0' with the quantities the family's physical rule looked at (their labels are the columns)."""
    labels = list(candidates[0].values)
    rows = ["| root h | c0 | " + " | ".join(labels) + " | verdict |", "|---|---|" + "---|" * len(labels) + "---|"]
    for cand in candidates:
        verdict = "critical point" if not cand.failures else "; ".join(cand.failures)
        values = " | ".join(n(cand.values[k], 8) for k in labels)
        rows.append(f"| {n(cand.h, 12)} | {n(cand.c0, 8)} | {values} | {verdict} |")
    return rows


def constants_table(meanings: dict[str, str], values: dict, closed_forms: dict, printed: dict | None) -> list[str]:
    """Rows of the constants table: name, meaning, 30 digits, closed form, and the printed value for the paper's model."""
    rows = ["| quantity | meaning | derived (30 digits) | closed form |" + (" paper printed |" if printed else ""),
            "|---|---|---|---|" + ("---|" if printed else "")]
    for name, meaning in meanings.items():
        closed = closed_forms.get(name)
        row = f"| `{name}` | {meaning} | {n(values[name], 30)} | {'$' + sp.latex(closed) + '$' if closed is not None else ''} |"
        if printed is not None:
            value, note = printed.get(name, ("", ""))
            row += f" {value + (' (' + note + ')' if note else '')} |"
        rows.append(row)
    return [*rows, ""]


def decimal_notes(model) -> list[str]:
    """The decimal literals of the model file, each with the exact rational it was read as (none: [])."""
    if not model.conversions:
        return []
    items = ", ".join(f"`{c.literal}` -> ${sp.latex(c.value)}$ ({c.where})" for c in model.conversions)
    return [f"Decimal literals, read as the exact rationals they denote (derive.model): {items}.\n"]


def input_notes(model, critical) -> list[str]:
    """How the model file was read: decimals made exact, and where the functions are not smooth."""
    lines = decimal_notes(model)
    if critical.breakpoints:
        kinds = {"kink": "not differentiable", "jump": "discontinuous", "smooth": "a branch boundary, smooth"}
        items = "; ".join(f"h = {n(b.h, 12)} ({b.function}: {kinds[b.kind]})" for b in critical.breakpoints)
        lo, hi = critical.piece
        piece = ", ".join(f"${name} = {sp.latex(expr)}$" for name, expr in critical.functions.items())
        lines.append(f"Points where the model's functions are not smooth: {items}. The critical point lies inside the smooth "
                     f"piece {n(lo, 8)} < h < {n(hi, 8)}, where {piece}; the derivation (local at h_c) uses it, and the "
                     "generated kernels evaluate the whole functions, clipping included.\n")
    return lines


def backing_table(verification: dict[str, dict], names) -> list[str]:
    """Which independent checks back each emitted constant (from each check's ``backs``)."""
    rows = ["Which check backs each emitted number:\n", "| constant | independent checks |", "|---|---|"]
    for name in names:
        checks = [check for check, rec in verification.items() if name in rec.get("backs", ())]
        rows.append(f"| `{name}` | {'; '.join(checks) if checks else '**none**'} |")
    return [*rows, ""]
