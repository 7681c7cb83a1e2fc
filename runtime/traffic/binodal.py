"""The binodal (coexistence curve) of a generated traffic model, and its checks.

A jam on a long ring has two plateaus, h_jam and h_free, joined by a kink and an antikink that
travel at one speed v. In the N -> infinity limit the plateaus depend on a only, not on the mean
headway h (h sets the jam fraction), and they satisfy the chord condition
v (h_free - h_jam) = w(h_free) - w(h_jam), w = U V (integrate the advance-delay equation across
one kink). They are computed from the travelling waves of :mod:`runtime.traffic.continuation`,
followed in a from near a_c by pseudo-arclength with the plateaus kept equally long, then
re-solved on rings of N, 2N, 4N, ... cars until they no longer change (the corrections fall
exponentially in N, at the decay rate of the kinks' tails). The weakly nonlinear theory is
eq. (coex), a = a_c (1 - (h - h_c)^2 / A^2), i.e. h = h_c -+ eps A at a = a_c (1 - eps^2) (a law whose
jams lie above its critical control: a = a_c (1 + eps^2), :func:`runtime.traffic.phase_theory.drag_at`).

The checks: :func:`near_critical` (the deviation from eq. (coex) as eps -> 0 and its power) and
:func:`mean_headway_independence` (the same plateaus at other jam fractions). Every point and
check row is an engine task (:mod:`runtime.traffic.phase_tasks`).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np
from scipy.optimize import brentq

from ..core.engine import Engine, TaskError
from ..core.errors import UsageError
from .arclength import Branch, follow
from .continuation import RingWave, move_cars, resize, solve, start
from .phase_defaults import BRANCH_EPS, BRANCH_N, DEFAULT_A_OVER_AC, NEAR_CRITICAL_EPS, TOL
from .phase_tasks import bound_module, load_ref, model_ref, run_tasks, wave_data, wave_from_data
from .phase_theory import (
    beyond,
    check_eps,
    check_unstable_side,
    control_name,
    critical_drag,
    drag_at,
    eps_of,
    flow_speed,
    growth_at,
    has_kink_theory,
    relative_drag,
    unstable_first,
)

__all__ = ["eps_of", "flow_speed"]  # re-exported: the phase diagram's callers read them here


def theory_plateaus(mod, a: float) -> tuple[float, float]:
    """(h_jam, h_free) of eq. (coex): h = h_c -+ A eps (nan for a law whose reduction is not mKdV)."""
    if not has_kink_theory(mod):
        return math.nan, math.nan
    eps = eps_of(mod, a)
    return mod.H_C - mod.AMPLITUDE * eps, mod.H_C + mod.AMPLITUDE * eps


@dataclass
class BinodalPoint:
    """Plateau headways at one drag a, from rings of growing size (the last is the estimate)."""

    a: float
    h_jam: float
    h_free: float
    v: float
    error: float  # |change| of the plateaus between the last two rings (an upper bound: exponential convergence)
    chord_residual: float  # v - (w_free - w_jam) / (h_free - h_jam), zero in the N -> infinity limit
    theory_h_jam: float
    theory_h_free: float
    growth_jam: float  # largest growth rate of the uniform flow at h_jam (> 0: inside the spinodal)
    growth_free: float
    ladder: list[dict] = field(default_factory=list)  # per ring: N, p, h, h_jam, h_free, v, seconds

    def row(self) -> dict:
        return asdict(self)


def converge_in_n(wave: RingWave, tol: float = TOL, m_max: int = 8192, min_rings: int = 2) -> BinodalPoint:
    """Resize the wave to rings of N, 2N, 4N, ... cars until the plateaus change by < tol
    (and at least min_rings rings), or until the grid would exceed m_max points."""
    mod = wave.mod
    ladder = []
    n = wave.n_cars
    while True:
        t0 = time.perf_counter()
        if n != wave.n_cars:
            wave = resize(wave, n)
        pl = wave.plateaus()
        ladder.append({"N": n, "p": wave.p, "h": wave.h, "h_jam": pl.h_jam, "h_free": pl.h_free, "v": wave.v,
                       "seconds": time.perf_counter() - t0})
        change = (max(abs(ladder[-1]["h_jam"] - ladder[-2]["h_jam"]), abs(ladder[-1]["h_free"] - ladder[-2]["h_free"]))
                  if len(ladder) > 1 else math.inf)
        if (change < tol and len(ladder) >= min_rings) or 2 * n * wave.p > m_max:
            break
        n *= 2
    last = ladder[-1]
    w_jam, w_free = flow_speed(mod, [last["h_jam"], last["h_free"]], wave.a)
    chord = last["v"] - (w_free - w_jam) / (last["h_free"] - last["h_jam"])
    th_jam, th_free = theory_plateaus(mod, wave.a)
    return BinodalPoint(wave.a, last["h_jam"], last["h_free"], last["v"], change, float(chord), th_jam, th_free,
                        _plateau_growth(mod, wave.a, last["h_jam"]), _plateau_growth(mod, wave.a, last["h_free"]), ladder)


def _plateau_growth(mod, a: float, h: float) -> float:
    """max over theta of Re sigma_+(theta), eq. (sigmapm), of the uniform flow at a plateau headway
    (> 0: the plateau lies inside the spinodal, linearly unstable as a uniform flow)."""
    theta = np.linspace(1e-3, math.pi, 2000)
    return float(max(growth_at(mod, a, h, t) for t in theta))


def first_ring(eps: float) -> int:
    """A ring on which a jam at eps has plateaus several kink widths long (width ~ 1/(eps theta-))."""
    if not eps > 0:
        raise ValueError(f"first_ring needs eps > 0 (the jam's kinks widen as 1/eps), got {eps!r}")
    n = BRANCH_N
    while n * eps < 12.8:
        n *= 2
    return n


@dataclass
class Binodal:
    points: list[BinodalPoint]
    branch: Branch
    collision: dict | None  # where the smallest headway reaches 0 ({"a", "h_jam"}), if the branch ends there
    seconds: float


def converge_task(ref: tuple[str, dict], tol: float, m_max: int, min_rings: int, item: dict) -> BinodalPoint:
    """One binodal point (an engine task): item {"a", "wave"}, the branch's wave at a as
    :func:`wave_data`, or None to solve it directly at a (a ring of :func:`first_ring` cars)."""
    mod = load_ref(ref)
    if item["wave"] is None:
        eps = eps_of(mod, item["a"])
        wave = start(mod, eps, first_ring(eps))
    else:
        wave = wave_from_data(mod, item["wave"])
    return converge_in_n(wave, tol=tol, m_max=m_max, min_rings=min_rings)


def binodal(model, a_values=None, tol: float = TOL, m_max: int = 8192, min_rings: int = 2,
            a_stop: float | None = None, progress=None, engine: Engine | None = None) -> Binodal:
    """The binodal at the drags a_values (default DEFAULT_A_OVER_AC a_c, down to where the branch ends).

    The branch is followed on BRANCH_N cars from a = a_c (1 - BRANCH_EPS^2) down to a_stop
    (default 0.05 a_c) or to its end; each point of the table is then converged in N, one
    engine task per point (engine: an open :class:`Engine`; None, in this process). Points
    closer to a_c than the start are solved directly from runtime.traffic.travelling on a ring
    long enough for their wider kinks. tol, m_max, min_rings: see :func:`converge_in_n`.
    A law whose jams lie above its critical control (CONTROL_SIDE = -1) is followed upwards from
    a_c (1 + BRANCH_EPS^2), its defaults a_c / DEFAULT_A_OVER_AC and a_stop a_c / 0.05
    (:func:`runtime.traffic.phase_theory.relative_drag`).
    """
    t0 = time.perf_counter()
    mod = bound_module(model)
    a_c, c = critical_drag(mod), control_name(mod)
    a_values = unstable_first(mod, a_values or [relative_drag(mod, x) for x in DEFAULT_A_OVER_AC])
    check_unstable_side(mod, a_values, "a_values")
    a_start = drag_at(mod, BRANCH_EPS)
    name = mod.MODEL["name"]
    try:
        wave0 = start(mod, BRANCH_EPS, BRANCH_N)
    except (RuntimeError, FloatingPointError) as exc:  # Newton's method from the theory's wave (a TravellingWaveError passes)
        raise UsageError(f"{name}: the binodal's branch could not start at {c} = {a_start:.6g} (eps = {BRANCH_EPS} from the "
                         f"critical point) on {BRANCH_N} cars: {exc}") from None
    branch = follow(wave0, a_stop if a_stop is not None else relative_drag(mod, 0.05),
                    targets=tuple(a for a in a_values if beyond(mod, a, a_start)), progress=progress)
    items = [{"a": a, "wave": wave_data(branch.at[a]) if beyond(mod, a, a_start) else None}
             for a in a_values if not beyond(mod, a, a_start) or a in branch.at]  # none beyond the end of the branch
    collision = _collision(branch)
    # the far points (finer grids, longer rings) take longest: submitted first, so the workers finish together
    try:
        points = run_tasks(engine, partial(converge_task, model_ref(mod), tol, m_max, min_rings), items[::-1],
                           f"{name} binodal")[::-1]
    except TaskError as exc:
        if not isinstance(exc.exception, RuntimeError | FloatingPointError):
            raise
        a = items[::-1][exc.index]["a"]
        # e.g. a law whose jam on the branch's ring has no flat plateaus yet (the IDM's long acceleration ramps):
        # the longer ring's guess, cars inserted at the plateaus' midpoints, is then too far for Newton's method
        wave = branch.at.get(a)
        flat = f"; {_flatness(wave)}" if wave is not None else f"; its plateaus on the branch's {BRANCH_N} cars may not be flat yet"
        done = ("; its exact jams on one fixed ring, without ring doubling: runtime.law.jams.jam_branch"
                if getattr(mod, "REDUCTION", None) == "KdV" else "")
        raise UsageError(f"{name}: no binodal: the branch on {BRANCH_N} cars ran from {c} = {a_start:.6g} ({branch.stopped_by}), "
                         f"but its jam at {c} = {a:.6g} ({a / a_c:.4g} {c}_c) could not be carried to longer rings (converge_in_n: "
                         f"{exc.exception}){flat}{done}") from None
    return Binodal(points, branch, collision, time.perf_counter() - t0)


def _flatness(wave: RingWave) -> str:
    """How much of the ring the jam's plateaus fill: the fractions of grid points within 1 % of the peak-to-peak
    headway of the lowest (jam) and highest (free) headway (two flat plateaus of a kink pair fill most of it)."""
    f = np.asarray(wave.f)
    spread = float(f.max() - f.min())
    jam, free = (100 * float(np.mean(np.abs(f - x) <= 0.01 * spread)) for x in (f.min(), f.max()))
    return (f"on the branch's {wave.n_cars} cars its headway is within 1 % of the jam's (free flow's) extreme on only "
            f"{jam:.0f} % ({free:.0f} %) of the ring: no flat plateaus to lengthen")


def _collision(branch: Branch) -> dict | None:
    """{"a", "h_jam"}: the drag at which the smallest headway of the wave reaches 0 (brentq on a),
    and the jam plateau there, when the branch stopped at a collision."""
    if not branch.stopped_by.startswith("collision") or len(branch.points) < 2:
        return None
    last = branch.points[-1]

    def min_headway(a: float) -> float:
        return solve(last, a=a).min_headway()

    inner = outer = last.a
    while min_headway(outer) > 0:  # the last point still has positive headways; step on along the branch
        inner, outer = outer, outer - 0.5 * (branch.points[-2].a - last.a)
    a = float(brentq(min_headway, min(inner, outer), max(inner, outer), xtol=1e-12))
    return {"a": a, "h_jam": solve(last, a=a).plateaus().h_jam}




def mean_headway_independence(wave: RingWave, fractions=(0.25, 0.75)) -> list[dict]:
    """Plateaus of the same jam at other mean headways: the jam made to fill the given fractions
    of the ring (cars moved between the plateaus, then solved at that fixed mean headway)."""
    pl = wave.plateaus()
    jam_cars = wave.n_cars * (pl.h_free - wave.h) / (pl.h_free - pl.h_jam)
    out = []
    for phi in fractions:
        w = move_cars(wave, round(phi * wave.n_cars - jam_cars))
        q = w.plateaus()
        out.append({"fraction": (pl.h_free - w.h) / (pl.h_free - pl.h_jam), "h": w.h, "h_jam": q.h_jam,
                    "h_free": q.h_free, "v": w.v, "d_jam": q.h_jam - pl.h_jam, "d_free": q.h_free - pl.h_free})
    return out


def near_critical_row(ref: tuple[str, dict], tol: float, m_max: int, eps: float) -> dict:
    """One row of :func:`near_critical` (an engine task): the exact plateaus at a = a_c (1 - eps^2)
    (:func:`runtime.traffic.phase_theory.drag_at`) and their deviations from eq. (coex)."""
    mod = load_ref(ref)
    a = drag_at(mod, eps)
    pt = converge_in_n(start(mod, eps, first_ring(eps)), tol=tol, m_max=m_max)
    d_jam, d_free = pt.h_jam - pt.theory_h_jam, pt.h_free - pt.theory_h_free
    return {"eps": eps, "a": a, "h_jam": pt.h_jam, "h_free": pt.h_free, "error": pt.error,
            "delta_jam": d_jam, "delta_free": d_free, "centre": 0.5 * (d_jam + d_free),
            "half_width": 0.5 * (d_free - d_jam),
            "delta_a_jam": float(mod.coexistence_curve(pt.h_jam) - a),
            "delta_a_free": float(mod.coexistence_curve(pt.h_free) - a),
            "N": pt.ladder[-1]["N"], "p": pt.ladder[-1]["p"]}


def near_critical(model, eps_values=NEAR_CRITICAL_EPS, tol: float = TOL, m_max: int = 8192,
                  engine: Engine | None = None) -> dict:
    """Deviation of the exact binodal from eq. (coex), h = h_c -+ A eps, as eps -> 0, and its power.

    delta_jam = h_jam - (h_c - A eps) and delta_free = h_free - (h_c + A eps) split into the
    shift of the centre, (delta_jam + delta_free)/2, and the change of the half-width,
    (delta_free - delta_jam)/2. Each is fitted by least squares, log |delta| against log eps
    (the power) and delta = c2 eps^2 + c3 eps^3 + c4 eps^4 (the coefficients). Also the
    deviation in the drag at the exact headways, a_coex(h) - a (one power higher, since
    d a_coex / d h = O(eps)). A part that vanishes identically (a symmetric model) has
    power None. One engine task per eps (engine: an open :class:`Engine`; None, in this process).
    """
    mod = bound_module(model)
    check_eps(mod, eps_values)
    rows = run_tasks(engine, partial(near_critical_row, model_ref(mod), tol, m_max), [float(e) for e in eps_values],
                f"{mod.MODEL['name']} near a_c")
    return near_critical_fits(rows)


def near_critical_fits(rows: list[dict]) -> dict:
    """{"rows", "fits"} of :func:`near_critical` from its rows (:func:`near_critical_row`)."""
    eps = np.array([r["eps"] for r in rows])
    fits = {}
    for key in ("delta_jam", "delta_free", "centre", "half_width", "delta_a_jam", "delta_a_free"):
        d = np.array([r[key] for r in rows])
        fits[key] = _power_fit(eps, d, max(r["error"] for r in rows))
    return {"rows": rows, "fits": fits}


def _power_fit(eps: np.ndarray, d: np.ndarray, noise: float) -> dict:
    """log-log slope of |d| (overall and between the two smallest eps) and d = c2 eps^2 + c3 eps^3 + c4 eps^4."""
    order = np.argsort(eps)
    eps, d = eps[order], d[order]
    basis = np.stack([eps**2, eps**3, eps**4], axis=1)[:, : max(1, min(3, len(eps) - 1))]
    coeff = np.linalg.lstsq(basis, d, rcond=None)[0]
    out = {f"c{j + 2}": float(c) for j, c in enumerate(coeff)}
    if np.all(np.abs(d) <= 100 * max(noise, 1e-14)):
        return {"power": None, "power_smallest": None, **out, "note": "vanishes (to the accuracy of the plateaus)"}
    if len(eps) < 2:
        return {"power": None, "power_smallest": None, **out, "note": "one eps only: no power to fit"}
    slope = np.polyfit(np.log(eps), np.log(np.abs(d)), 1)[0]
    local = math.log(abs(d[1] / d[0])) / math.log(eps[1] / eps[0])
    return {"power": float(slope), "power_smallest": float(local), **out}


def independence_task(ref: tuple[str, dict], item: dict) -> dict:
    """The mean-headway check (an engine task): the jam at item["a"] (item["wave"] as :func:`wave_data`,
    or None to solve it directly) on a ring of at least 256 cars, made to fill 30 % and 70 % of it."""
    mod = load_ref(ref)
    a = item["a"]
    if item["wave"] is None:
        wave = start(mod, eps_of(mod, a), first_ring(eps_of(mod, a)))
    else:
        wave = wave_from_data(mod, item["wave"])
    ring = wave if wave.n_cars >= 256 else resize(wave, 256)
    return {"a": a, "N": ring.n_cars, "rows": mean_headway_independence(ring, fractions=(0.3, 0.7))}


def check_task(ref: tuple[str, dict], tol: float, m_max: int, item: dict) -> dict:
    """A task of the checks (one engine job for both kinds): {"kind": "independence", ...} or
    {"kind": "near_critical", "eps": eps}."""
    if item["kind"] == "independence":
        return independence_task(ref, item)
    return near_critical_row(ref, tol, m_max, item["eps"])

