"""The phase diagram of a law whose critical point reduces to KdV (the IDM): exact jams on the sweeps' ring.

:func:`runtime.traffic.phase.phase_diagram` converges a kink-antikink pair's plateaus in N (the binodal).
A KdV law's jams on the rings its continuation reaches are one ramp-shaped wave, not two plateaus joined by
kinks (measured on the IDM: on 64 cars the headway is within 1 % of its extremes on 5 % / 4 % of the ring),
and ring doubling does not carry them to longer rings (runtime.traffic.binodal refuses, naming this module's
source). What the exact lattice does give for such a law is recorded instead, on the ring the density sweeps
run on (N = the sweeps' cars, mean headway H_C):

* the one-jam travelling wave at each control value, from the ring's Hopf point into the unstable side
  (:func:`runtime.law.jams.jam_branch`): its jam and free-flow headways (the extremes of the wave), speed and
  residual. These depend on N (they are not the N -> infinity binodal) and are labelled so;
* that ring's jam at the fundamental diagram's control value carried to rings of 2, 4, 8 times as many cars at
  the same mean headway (:func:`runtime.law.longer_rings.jam_ladder`): what it becomes as N -> infinity, two
  lengthening plateaus (excess cars (h_max - h) N doubling with N) or a solitary jam (tending to a constant;
  the IDM's, measured);
* the spinodal (the neutral curve, :func:`runtime.traffic.spinodal.spinodal_curve`);
* the fundamental diagram at one control value with the density sweeps up and down
  (:func:`runtime.traffic.fundamental.fundamental_diagram`), its jam line and "metastable" band taken from
  that ring's jam extremes (where a uniform flow outside the spinodal and a jam coexist on this ring).

The record is DIR/phase_diagram.json (``"binodal": []`` with ``"binodal_reason"``, and ``"ring_jams"``),
phase_diagram.md and the two figures, written through a staging folder like the binodal's record.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import UsageError
from ..traffic.phase_theory import unstable_first
from ..traffic.travelling import TravellingWaveError
from .frame import control_side
from .jams import JamBranch, hopf_control, jam_branch
from .longer_rings import jam_ladder

#: why the record has no binodal (it is stored in the record and printed in its summary)
BINODAL_REASON = ("the law's reduction at its critical point is KdV: its jams on the rings the continuation reaches "
                  "are one ramp-shaped wave without plateaus, so there is no kink-antikink pair to carry to N -> infinity; "
                  "the jams below are the exact one-jam waves of the sweeps' ring, and one of them carried to longer "
                  "rings at its mean headway")


#: the fundamental diagram's jam is carried to rings of these multiples of the sweeps' N (at its mean headway)
RING_LADDER = (2, 4, 8)


@dataclass(frozen=True)
class RingJamBand:
    """The jam and free-flow headways of the ring's one-jam wave at the fundamental diagram's control value (read by
    :func:`runtime.traffic.fundamental.fundamental_diagram` where a binodal point stands otherwise)."""

    h_jam: float
    h_free: float


def ring_jams(mod, a_values, n_cars: int, h: float) -> tuple[dict, JamBranch]:
    """The one-jam waves of :func:`runtime.law.jams.jam_branch` on n_cars cars at mean headway h: as plain data,
    and the branch itself (its waves).

    Values at or short of the ring's Hopf point (no jam on this ring: at or above it, or at or below it for a law
    with CONTROL_SIDE = -1) are left out and listed under ``"above_hopf"`` (the key named for CONTROL_SIDE = +1)."""
    plain = getattr(mod, "__plain_module__", mod)
    name, control, side = mod.MODEL.get("name"), plain.CONTROL, control_side(mod)
    a_sorted = unstable_first(mod, a_values)
    try:
        a_h = hopf_control(mod, n_cars, h, a_sorted[-1])
    except TravellingWaveError as exc:
        raise UsageError(f"{name}: phase-diagram: no jam on the sweeps' ring of {n_cars} cars at h = {h:.6g}: {exc}") from None
    below = [a for a in a_sorted if side * (a_h * (1 - side * 1e-3) - a) >= 0]
    branch = jam_branch(mod, n_cars, h, below)
    return {"n_cars": n_cars, "h": h, "control": control, "hopf": branch.hopf, "stopped_by": branch.stopped_by,
            "above_hopf": [a for a in a_sorted if a not in below], "rows": [r.row() for r in branch.records]}, branch


def ring_ladder(wave, factors: tuple[int, ...] = RING_LADDER) -> dict:
    """The wave carried to rings of factors x N cars at its mean headway (:func:`runtime.law.longer_rings.jam_ladder`),
    as plain data, with the verdict: the ratio of (h_max - h) N between the last two rings (2 for a kink pair whose
    plateaus lengthen, -> 1 for a solitary jam)."""
    rungs, why = jam_ladder(wave, [f * wave.n_cars for f in factors])
    ratio = rungs[-1].excess / rungs[-2].excess if len(rungs) > 1 else math.nan
    return {"h": wave.h, "a": wave.control, "stopped_by": why, "excess_ratio": ratio, "rows": [r.row() for r in rungs]}


def kdv_phase_diagram(mod, folder: Path, a_list: list[float], a_fd: float, sweep: dict, engine, metadata: dict,
                      backend: Callable[[], dict], t_start: float) -> Path:
    """The record of the module docstring, written to folder: ``metadata`` is the caller's (completed here with
    ``backend()``, the engine's jobs, and the seconds since ``t_start``); the sweeps run on ``engine``."""
    from ..traffic.fundamental import fundamental_diagram
    from ..traffic.spinodal import spinodal_curve

    t0 = time.perf_counter()
    name = mod.MODEL["name"]
    jams, branch = ring_jams(mod, a_list, int(sweep["n_cars"]), float(mod.H_C))
    at_fd = next((r for r in branch.records if r.a == a_fd), None)
    if at_fd is None:
        raise UsageError(f"{name}: phase-diagram: no jam at {jams['control']} = {a_fd:.6g} on the sweeps' ring of "
                         f"{jams['n_cars']} cars at h = {jams['h']:.6g} (its Hopf point {jams['hopf']:.6g}; "
                         f"{jams['stopped_by']}): choose --a-fundamental past it, on its unstable side")
    t_jams = time.perf_counter()
    ladder = ring_ladder(at_fd.wave)
    t1 = time.perf_counter()
    fd = fundamental_diagram(mod, a_fd, RingJamBand(at_fd.h_min, at_fd.h_max), **sweep, engine=engine)
    t2 = time.perf_counter()
    scale = float(mod.H_C)
    floor = float(getattr(mod, "H_MIN", 0.0) or 0.0)
    lows = [r["h_min"] for r in jams["rows"]] or [mod.H_C]
    highs = [r["h_max"] for r in jams["rows"]] or [mod.H_C]
    h_grid = np.linspace(max(0.02 * scale, floor + 1e-6 * scale, min(lows) - 0.3 * scale), max(highs) + 0.5 * scale, 300)
    metadata["engine"] = backend()
    metadata["seconds"] = {"ring_jams": t_jams - t0, "ring_ladder": t1 - t_jams, "sweeps": t2 - t1,
                           "total": time.perf_counter() - t_start}
    metadata["parameters"]["ring_ladder"] = list(RING_LADDER)
    data = {"binodal": [], "binodal_reason": BINODAL_REASON, "ring_jams": jams, "ring_ladder": ladder,
            "spinodal": spinodal_curve(mod, h_grid), "fundamental": fd, "branch": None, "spinodal_crossings": [],
            "mean_headway_independence": None, "near_critical": None, "quick": metadata["parameters"]["checks"] is False,
            "metadata": metadata}
    from ..traffic.phase_record import write_record

    return write_record(folder, data, summary=summary_markdown, plot_phase=plot_ring_jams)


def summary_markdown(data: dict) -> str:
    """The Markdown summary of a KdV law's record: why no binodal, the ring's jams, the hysteresis."""
    from ..traffic.phase_record import fundamental_section

    meta, jams, fd = data["metadata"], data["ring_jams"], data["fundamental"]
    a_c, c = meta["constants"]["a_c"], jams["control"]
    lines = [f"# Phase diagram of {meta['model']} (reduction KdV)", "",
             f"Written by `python -m runtime phase-diagram {meta['model']}` (runtime {meta['code_version']['runtime']}, "
             f"git {meta['code_version']['git']}; model sha256 {meta['sha256'][:16]}...; {meta['seconds']['total']:.0f} s). "
             "Figures: phase_diagram.png, fundamental_diagram.png.", "",
             f"No binodal: {data['binodal_reason']}.", "",
             f"## One-jam waves on N = {jams['n_cars']} cars at h = {jams['h']:.6g} (not N -> infinity)", "",
             f"The ring's Hopf point: {c} = {jams['hopf']:.8g} ({jams['hopf'] / a_c:.6f} {c}_c); the branch {branch_end(jams)}."
             + (f" No jam on this ring at {', '.join(f'{a:.6g}' for a in jams['above_hopf'])} (at it or on its stable side)."
                if jams["above_hopf"] else ""), "",
             f"| {c}/{c}_c | {c} | h_min (jam) | h_max (free) | v (cars/time) | c = u - v h | speeds | residual | p |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in jams["rows"]:
        lines.append(f"| {r['a'] / a_c:.3f} | {r['a']:.6g} | {r['h_min']:.8f} | {r['h_max']:.8f} | {r['v']:.8f} | "
                     f"{r['c']:.6f} | {r['speed_min']:.4f} .. {r['speed_max']:.4f} | {r['residual']:.1e} | {r['p']} |")
    lad = data["ring_ladder"]
    verdict = ("both plateaus lengthen (a kink pair)" if lad["excess_ratio"] > 1.5 else
               "the excess cars of the jam stay nearly fixed while the rest of the ring tends to h: a solitary jam, "
               "no coexisting plateaus") if math.isfinite(lad["excess_ratio"]) else "one ring only"
    lines += ["", f"## The jam at {c} = {lad['a']:.6g} on longer rings at h = {lad['h']:.6g}", "",
              f"runtime.law.longer_rings.jam_ladder: {lad['stopped_by']}; (h_max - h) N grew by x {lad['excess_ratio']:.4f} "
              f"between the last two rings (x 2 for a kink pair): {verdict}.", "",
              "| N | h_min | h_max | jam midpoint | free midpoint | v (cars/time) | (h_max - h) N | p |",
              "|---|---|---|---|---|---|---|---|"]
    for r in lad["rows"]:
        lines.append(f"| {r['N']} | {r['h_min']:.6f} | {r['h_max']:.6f} | {r['h_jam_mid']:.6f} | {r['h_free_mid']:.6f} | "
                     f"{r['v']:.9f} | {r['excess']:.2f} | {r['p']} |")
    lines += fundamental_section(fd, c, a_c, "The ring's jam h_min, h_max")
    return "\n".join(lines) + "\n"


def branch_end(jams: dict) -> str:
    """'reached a = ...', or 'stopped: why' (the jam branch's ``stopped_by``)."""
    why = jams["stopped_by"]
    return why if why.startswith("reached") else f"stopped: {why}"


def plot_ring_jams(data: dict, path: Path) -> Path:
    """control / control_c against h: the spinodal and the ring's jam extremes (the N -> infinity binodal's place)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meta, jams = data["metadata"], data["ring_jams"]
    a_c, c = meta["constants"]["a_c"], jams["control"]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    sp = [s for s in data["spinodal"] if math.isfinite(s["a"])]
    ax.plot([s["h"] for s in sp], [s["a"] / a_c for s in sp], color="tab:red", lw=1.5, label="spinodal (neutral curve)")
    rows = jams["rows"]
    a_r = [r["a"] / a_c for r in rows]
    ax.plot([r["h_min"] for r in rows], a_r, "k.-", ms=5, lw=0.8, label=f"one-jam wave, N = {jams['n_cars']}: h_min, h_max")
    ax.plot([r["h_max"] for r in rows], a_r, "k.-", ms=5, lw=0.8)
    ax.plot([meta["constants"]["h_c"]], [1.0], "o", color="tab:blue", ms=5, label="critical point")
    ax.axhline(jams["hopf"] / a_c, color="0.5", ls=":", lw=1, label="the ring's Hopf point")
    ax.set_xlabel("headway h")
    ax.set_ylabel(f"${c} / {c}_c$")
    ax.set_title(f"{meta['model']}: KdV at the critical point, no binodal (jams on N = {jams['n_cars']}, "
                 f"h = {jams['h']:.4g})", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
