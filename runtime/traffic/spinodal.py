"""The spinodal of a generated traffic model: the neutral curve a_n(h), eq. (neutral).

The uniform flow of headway h is linearly unstable where a < a_n(h) (``neutral_curve`` of the
generated module; a law whose flow destabilises as its control grows: where a > a_n(h)); between the
spinodal and the binodal (:mod:`runtime.traffic.binodal`) it is metastable. :func:`spinodal_crossings` finds
where the two curves meet along a continued branch.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .arclength import Branch
from .continuation import RingWave, solve
from .phase_tasks import bound_module
from .phase_theory import beyond, control_name, control_side, critical_drag, headway_floor, headway_scale, past_critical


def spinodal_curve(model, h_values) -> list[dict]:
    """The neutral curve a_n(h), eq. (neutral), on a grid of headways."""
    mod = bound_module(model)
    floor = headway_floor(mod)  # a law's neutral curve is nan at or below its minimum headway
    return [{"h": float(h), "a": float(mod.neutral_curve(h)) if h > floor else math.nan} for h in h_values]


def spinodal_headways(model, a: float, h_span: float = 20.0) -> tuple[float, float]:
    """(h_lo, h_hi) with a_n = a: the uniform flow is linearly unstable for h_lo < h < h_hi (a beyond a_c: below it,
    or above it for a law with CONTROL_SIDE = -1)."""
    mod = bound_module(model)
    side = control_side(mod)

    def g(h: float) -> float:  # > 0: unstable at h
        value = side * (float(mod.neutral_curve(h)) - a)
        return value if math.isfinite(value) else -abs(a)  # no neutral value at h (a law): stable there

    if g(mod.H_C) <= 0:
        where, c = past_critical(side), control_name(mod)
        raise ValueError(f"{c} = {a} is not {where} {c}_c = {critical_drag(mod)}: no unstable headways")
    scale, floor = headway_scale(mod), headway_floor(mod)  # a law's headways are in its own units
    roots = []
    for direction in (-1.0, 1.0):
        grid = mod.H_C + direction * scale * np.geomspace(1e-3, h_span, 400)
        grid = grid[grid > floor] if direction < 0 else grid
        vals = np.array([g(h) for h in grid])
        k = int(np.argmax(vals <= 0))
        if vals[k] > 0:
            roots.append(math.nan)
            continue
        inner = mod.H_C if k == 0 else grid[k - 1]
        roots.append(float(brentq(g, min(inner, grid[k]), max(inner, grid[k]), xtol=1e-13)))
    return roots[0], roots[1]


def spinodal_crossings(mod, branch: Branch) -> list[dict]:
    """Drags at which the spinodal meets the binodal (h_jam = h_lo or h_free = h_hi of
    :func:`spinodal_headways`), located along the branch and refined by brentq on a.

    Where the spinodal lies outside the binodal, the plateau of that side is itself linearly
    unstable as a uniform flow, and there is no metastable band on that side.
    """
    out = []
    a_c = critical_drag(mod)
    pts = [w for w in branch.points if beyond(mod, w.a, a_c)]

    def gap(w: RingWave, side: int) -> float:
        lo, hi = spinodal_headways(mod, w.a)
        pl = w.plateaus()
        return lo - pl.h_jam if side == 0 else pl.h_free - hi

    for side, name in ((0, "jam"), (1, "free")):
        gaps = [gap(w, side) for w in pts]
        for i in range(len(pts) - 1):
            if gaps[i] * gaps[i + 1] < 0:
                near = pts[i]
                lo, hi = sorted((pts[i].a, pts[i + 1].a))
                a = brentq(lambda x, near=near, side=side: gap(solve(near, a=x), side), lo, hi, xtol=1e-10)
                # gaps[i] < 0: on pts[i]'s side of the crossing the plateau lies inside the spinodal
                out.append({"side": name, "a": float(a), "a_over_ac": float(a / a_c),
                            "spinodal_outside_above": bool((gaps[i] < 0) == (pts[i].a > pts[i + 1].a))})
    return out

