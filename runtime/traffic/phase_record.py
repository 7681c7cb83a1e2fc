"""The phase diagram's record: DIR/phase_diagram.json, its Markdown summary and its figures.

:func:`write_record` writes them through a staging folder (:func:`runtime.core.outputs.staged_folder`),
so an error or an interrupt leaves the previous record as it was; :func:`summary_markdown` is the
summary of a record (the binodal table beside eq. (coex), the branch's end, the checks, the
hysteresis).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..core.outputs import record_files, staged_folder

RECORD = "phase_diagram.json"


def write_record(folder: Path, data: dict, summary=None, plot_phase=None) -> Path:
    """Write data as folder/RECORD beside phase_diagram.md and the figures (all or nothing); returns the record's path.

    summary, plot_phase: the Markdown summary and the phase figure of the record's kind (default the binodal's,
    :func:`summary_markdown` and :func:`runtime.traffic.phase_plots.plot_phase`; a KdV law's: runtime.law.jam_diagram)."""
    from . import phase_plots

    summary, plot_phase = summary or summary_markdown, plot_phase or phase_plots.plot_phase
    with staged_folder(folder, record=RECORD) as staging:
        (staging / "phase_diagram.md").write_text(summary(data), encoding="utf-8")
        plot_phase(data, staging / "phase_diagram.png")
        phase_plots.plot_fundamental(data, staging / "fundamental_diagram.png")
        data["metadata"]["files"] = record_files(staging, RECORD)
        (staging / RECORD).write_text(json.dumps(data, indent=1, allow_nan=True), encoding="utf-8")
    return folder / RECORD


def summary_markdown(data: dict) -> str:
    """A Markdown summary of a phase_diagram.json record: the binodal table with the theory, the
    convergence in N, the branch's end, the eps -> 0 deviation and the hysteresis."""
    meta = data["metadata"]
    a_c = meta["constants"]["a_c"]
    c = meta["constants"].get("control", "a")  # a law's control parameter (the drag a of the U, V family)
    lines = [f"# Phase diagram of {meta['model']}", "",
             f"Written by `python -m runtime phase-diagram {meta['model']}` (runtime {meta['code_version']['runtime']}, "
             f"git {meta['code_version']['git']}; model sha256 {meta['sha256'][:16]}...; {meta['seconds']['total']:.0f} s). "
             "Figures: phase_diagram.png, fundamental_diagram.png.", "",
             "## Binodal (N -> infinity) beside eq. (coex)", "",
             f"| {c}/{c}_c | h_jam | h_free | v (cars/time) | theory h_jam | theory h_free | rings N | p | last change |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in data["binodal"]:
        rings = ", ".join(str(r["N"]) for r in p["ladder"])
        lines.append(f"| {p['a'] / a_c:.3f} | {p['h_jam']:.10f} | {p['h_free']:.10f} | {p['v']:.8f} | "
                     f"{p['theory_h_jam']:.6f} | {p['theory_h_free']:.6f} | {rings} | {p['ladder'][-1]['p']} | {p['error']:.1e} |")
    # speed_jam: the uniform flow's speed at the jam plateau; nan where a law has no positive one (its kernel's V_e)
    backwards = [p for p in data["binodal"] if "speed_jam" in p and not p["speed_jam"] > 0]
    if backwards:
        where = ", ".join(f"{p['a'] / a_c:.3f} (h_jam = {p['h_jam']:.6g})" for p in backwards)
        lines += ["", f"At {c}/{c}_c = {where} the jam plateau has no forward uniform flow (its speed V_e(h_jam) is "
                  "not positive): the jam's cars stand or drive backwards there, which the law allows."]
    br = data["branch"]
    lines += ["", f"Branch (pseudo-arclength on {br['points'][0]['N']} cars, {len(br['points'])} points): stopped by "
              f"{br['stopped_by']}" + (f"; the smallest headway is 0 at {c} = {br['collision']['a']:.8g} = "
                                        f"{br['collision']['a'] / a_c:.6f} {c}_c (h_jam there {br['collision']['h_jam']:.2e})"
                                        if br.get("collision") else "") + (f"; folds at {br['folds']}" if br["folds"] else
                                                                              "; no fold") + "."]
    for x in data.get("spinodal_crossings") or []:
        lines.append(f"The spinodal crosses the binodal on the {x['side']} side at {c} = {x['a_over_ac']:.6f} {c}_c "
                     f"({'above' if x['spinodal_outside_above'] else 'below'} it the {x['side']} plateau is linearly "
                     "unstable as a uniform flow: no metastable band on that side).")
    ind = data.get("mean_headway_independence")
    if ind:
        worst = max(max(abs(r["d_jam"]), abs(r["d_free"])) for r in ind["rows"])
        fr = ", ".join(f"{r['fraction']:.2f}" for r in ind["rows"])
        lines.append(f"Mean-headway independence at {c} = {ind['a'] / a_c:.3f} {c}_c, N = {ind['N']}: jam fractions {fr} "
                     f"instead of 1/2 change the plateaus by at most {worst:.1e}.")
    nc = data.get("near_critical")
    if nc:
        sign = "+" if meta["constants"].get("control_side", 1) == -1 else "-"
        lines += ["", f"## Deviation from eq. (coex) as eps -> 0 ({c} = {c}_c (1 {sign} eps^2))", "",
                  "| eps | N | h_jam - (h_c - A eps) | h_free - (h_c + A eps) | centre shift | half-width change |",
                  "|---|---|---|---|---|---|"]
        for r in nc["rows"]:
            lines.append(f"| {r['eps']:g} | {r['N']} | {r['delta_jam']:.6e} | {r['delta_free']:.6e} | {r['centre']:.6e} | "
                         f"{r['half_width']:.6e} |")
        for key in ("centre", "half_width", "delta_jam", "delta_free"):
            f = nc["fits"][key]
            power = f.get("note", "vanishes") if f["power"] is None else f"power {f['power']:.3f} (smallest pair {f['power_smallest']:.3f})"
            lines.append(f"- {key}: {power}; fit c2 eps^2 + c3 eps^3 + c4 eps^4: c2 = {f['c2']:.5g}, "
                         f"c3 = {f.get('c3', math.nan):.5g}")
    lines += fundamental_section(data["fundamental"], c, a_c, "Binodal h_jam, h_free")
    return "\n".join(lines) + "\n"


def fundamental_section(fd: dict, c: str, a_c: float, band: str) -> list[str]:
    """The summary's lines on the fundamental diagram: its jam band (``band`` names it), the spinodal, the sweeps."""
    hy, sw = fd["hysteresis"], fd["sweep"]
    return ["", f"## Fundamental diagram at {c} = {fd['a'] / a_c:.3f} {c}_c", "",
            f"{band} = {fd['binodal']['h_jam']:.6f}, {fd['binodal']['h_free']:.6f}; spinodal "
            f"h_lo, h_hi = {fd['spinodal']['h_lo']:.6f}, {fd['spinodal']['h_hi']:.6f}. Sweeps: {sw['n_cars']} cars, "
            f"{sw['t_run']:g} time units per density, dh = {sw['dh']:.6g}, noise {sw['noise']:g} ({sw['seconds']:.0f} s). "
            f"Density up: jammed for h in {_span(hy['up_jammed_h'])}; density down: jammed for h in "
            f"{_span(hy['down_jammed_h'])}."]


def _span(pair) -> str:
    return "none" if not pair else f"[{pair[0]:.4f}, {pair[1]:.4f}]"

