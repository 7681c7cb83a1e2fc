"""The exact phase diagram of a generated traffic model: binodal, spinodal, fundamental diagram.

* **Binodal (coexistence curve).** A jam on a long ring has two plateaus, h_jam and h_free,
  joined by a kink and an antikink that travel at one speed v. In the N -> infinity limit
  the plateaus depend on a only, not on the mean headway h (h sets the jam fraction), and
  they satisfy the chord condition v (h_free - h_jam) = w(h_free) - w(h_jam), w = U V
  (integrate the advance-delay equation across one kink). They are computed from the
  travelling waves of :mod:`runtime.traffic.continuation`, followed in a from near a_c by
  pseudo-arclength with the plateaus kept equally long, then re-solved on rings of
  N, 2N, 4N, ... cars until they no longer change (the corrections fall exponentially in
  N, at the decay rate of the kinks' tails). The weakly nonlinear theory is eq. (coex),
  a = a_c (1 - (h - h_c)^2 / A^2), i.e. h = h_c -+ eps A at a = a_c (1 - eps^2).
* **Spinodal (neutral curve).** The uniform flow of headway h is linearly unstable where
  a < a_n(h), eq. (neutral) (``neutral_curve`` of the generated module); between the
  spinodal and the binodal it is metastable.
* **Fundamental diagram** at one a: the flux q = rho w(1/rho) of the uniform flow
  (stable, metastable, unstable), the jam line (the flux of the jammed state, linear in
  rho between the two plateau densities), and adiabatic density sweeps of the RK4
  simulator up and down (each run starts from the previous end state, rescaled to the new
  mean headway), which show the hysteresis loop. The down sweep starts at the dense end from
  the uniform flow (plus its own seeded perturbation), where that flow is the only state
  (outside the binodal and the spinodal), so the two sweeps are independent.

:func:`phase_diagram` writes DIR/phase_diagram.json and the figures (staged: an error or an
interrupt leaves the previous record as it was). Its independent work runs as tasks of
:mod:`runtime.core.engine` (in-process, a local Dask cluster or a remote one; the results are
bitwise the same on each): the convergence in N of every binodal point, the rows of
:func:`near_critical` and the mean-headway check, and the two density sweeps. A task gets the
generated module's path and plain data (a wave as :func:`wave_data`) and rebuilds the rest.

Imports from the existing code: :func:`runtime.core.loader.load_generated` and
``generated_sha256``, :func:`runtime.core.bound.bind`, :class:`runtime.core.engine.Engine`,
``check_output_folder``, ``staged_folder`` and ``record_files`` of :mod:`runtime.core.outputs`,
:func:`runtime.traffic.simulate.simulate` (``init="state"``), ``runtime.__version__``, and
:mod:`runtime.traffic.continuation`.
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from .. import __version__
from ..core.bound import bind
from ..core.engine import Engine
from ..core.errors import UsageError
from ..core.loader import generated_sha256, load_generated
from ..core.outputs import check_output_folder, record_files, staged_folder
from .continuation import Branch, RingWave, follow, move_cars, resize, solve, start
from .simulate import simulate

PHASE_VERSION = "phase 0.2"
RECORD = "phase_diagram.json"
#: the branch is started from runtime.traffic.travelling at this eps (a = a_c (1 - eps^2)), on BRANCH_N cars
BRANCH_EPS = 0.2
BRANCH_N = 64
#: default drags of the binodal table, in units of a_c
DEFAULT_A_OVER_AC = (0.99, 0.98, 0.96, 0.94, 0.92, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3)


def _module(model):
    """The generated module (a plain parametric one bound at its defaults: its kernels take the parameters)."""
    return bind(model if hasattr(model, "MODEL") else load_generated(model))


# --- engine tasks: plain data in, plain data out ---------------------------------------------


def model_ref(mod) -> tuple[str, dict]:
    """What a task needs to load the model in a worker: the generated file's path and the parameter
    values it is bound at (runtime.core.bound; none for a model without parameters)."""
    return str(Path(mod.__file__).resolve()), dict(mod.MODEL.get("bound_parameters") or {})


def load_ref(ref: tuple[str, dict]):
    """The generated module of :func:`model_ref` (imported once per process by runtime.core.loader)."""
    path, values = ref
    return bind(load_generated(path), values)


def wave_data(wave: RingWave) -> dict:
    """A RingWave as plain data (everything but its module), for an engine task."""
    return {"n_cars": wave.n_cars, "p": wave.p, "f": np.array(wave.f), "v": wave.v, "h": wave.h, "a": wave.a,
            "residual": wave.residual}


def wave_from_data(mod, data: dict) -> RingWave:
    """The RingWave of :func:`wave_data` (bit for bit the same numbers)."""
    f = np.array(data["f"], dtype=float)
    f.flags.writeable = False
    return RingWave(mod, int(data["n_cars"]), int(data["p"]), f, float(data["v"]), float(data["h"]), float(data["a"]),
                    float(data["residual"]))


def _run(engine: Engine | None, fn, tasks: list, desc: str) -> list:
    """[fn(t) for t in tasks] on the engine (None: in this process)."""
    if engine is None:
        with Engine(workers=0) as local:
            return local.run(fn, tasks, progress=False, desc=desc)
    return engine.run(fn, tasks, desc=desc, unit="task")


def eps_of(mod, a: float) -> float:
    """eps of a = a_c (1 - eps^2)."""
    return math.sqrt(1.0 - a / mod.A_C)


def theory_plateaus(mod, a: float) -> tuple[float, float]:
    """(h_jam, h_free) of eq. (coex): h = h_c -+ A eps."""
    eps = eps_of(mod, a)
    return mod.H_C - mod.AMPLITUDE * eps, mod.H_C + mod.AMPLITUDE * eps


def flow_speed(mod, h):
    """Speed of the cars in the uniform flow of headway h: w(h) = U(h) V(h)."""
    u, v = np.vectorize(mod.site, otypes=[float, float])(np.asarray(h, dtype=float))
    return u * v


# --- binodal ------------------------------------------------------------------------------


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


def converge_in_n(wave: RingWave, tol: float = 1e-12, m_max: int = 8192, min_rings: int = 2) -> BinodalPoint:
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
    w_jam, w_free = flow_speed(mod, [last["h_jam"], last["h_free"]])
    chord = last["v"] - (w_free - w_jam) / (last["h_free"] - last["h_jam"])
    th_jam, th_free = theory_plateaus(mod, wave.a)
    return BinodalPoint(wave.a, last["h_jam"], last["h_free"], last["v"], change, float(chord), th_jam, th_free,
                        _plateau_growth(mod, wave.a, last["h_jam"]), _plateau_growth(mod, wave.a, last["h_free"]), ladder)


def _plateau_growth(mod, a: float, h: float) -> float:
    """max over theta of Re sigma_+(theta), eq. (sigmapm), of the uniform flow at a plateau headway
    (> 0: the plateau lies inside the spinodal, linearly unstable as a uniform flow)."""
    theta = np.linspace(1e-3, math.pi, 2000)
    return float(max(mod.growth_rate(t, a, h).real for t in theta))


def first_ring(eps: float) -> int:
    """A ring on which a jam at eps has plateaus several kink widths long (width ~ 1/(eps theta-))."""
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


def binodal(model, a_values=None, tol: float = 1e-12, m_max: int = 8192, min_rings: int = 2,
            a_stop: float | None = None, progress=None, engine: Engine | None = None) -> Binodal:
    """The binodal at the drags a_values (default DEFAULT_A_OVER_AC a_c, down to where the branch ends).

    The branch is followed on BRANCH_N cars from a = a_c (1 - BRANCH_EPS^2) down to a_stop
    (default 0.05 a_c) or to its end; each point of the table is then converged in N, one
    engine task per point (engine: an open :class:`Engine`; None, in this process). Points
    closer to a_c than the start are solved directly from runtime.traffic.travelling on a ring
    long enough for their wider kinks. tol, m_max, min_rings: see :func:`converge_in_n`.
    """
    t0 = time.perf_counter()
    mod = _module(model)
    a_values = sorted((float(a) for a in (a_values or [x * mod.A_C for x in DEFAULT_A_OVER_AC])), reverse=True)
    a_start = mod.A_C * (1 - BRANCH_EPS**2)
    wave0 = start(mod, BRANCH_EPS, BRANCH_N)
    branch = follow(wave0, a_stop if a_stop is not None else 0.05 * mod.A_C,
                    targets=tuple(a for a in a_values if a < a_start), progress=progress)
    items = [{"a": a, "wave": None if a >= a_start else wave_data(branch.at[a])}
             for a in a_values if a >= a_start or a in branch.at]  # none beyond the end of the branch
    collision = _collision(branch)
    # the far points (finer grids, longer rings) take longest: submitted first, so the workers finish together
    points = _run(engine, partial(converge_task, model_ref(mod), tol, m_max, min_rings), items[::-1],
                  f"{mod.MODEL['name']} binodal")[::-1]
    return Binodal(points, branch, collision, time.perf_counter() - t0)


def _collision(branch: Branch) -> dict | None:
    """{"a", "h_jam"}: the drag at which the smallest headway of the wave reaches 0 (brentq on a),
    and the jam plateau there, when the branch stopped at a collision."""
    if not branch.stopped_by.startswith("collision") or len(branch.points) < 2:
        return None
    last = branch.points[-1]

    def min_headway(a: float) -> float:
        return solve(last, a=a).min_headway()

    lo = hi = last.a
    while min_headway(lo) > 0:  # the last point still has positive headways; step on below it
        hi, lo = lo, lo - 0.5 * (branch.points[-2].a - last.a)
    a = float(brentq(min_headway, lo, hi, xtol=1e-12))
    return {"a": a, "h_jam": solve(last, a=a).plateaus().h_jam}


def spinodal_crossings(mod, branch: Branch) -> list[dict]:
    """Drags at which the spinodal meets the binodal (h_jam = h_lo or h_free = h_hi of
    :func:`spinodal_headways`), located along the branch and refined by brentq on a.

    Where the spinodal lies outside the binodal, the plateau of that side is itself linearly
    unstable as a uniform flow, and there is no metastable band on that side.
    """
    out = []
    pts = [w for w in branch.points if w.a < mod.A_C]

    def gap(w: RingWave, side: int) -> float:
        lo, hi = spinodal_headways(mod, w.a)
        pl = w.plateaus()
        return lo - pl.h_jam if side == 0 else pl.h_free - hi

    for side, name in ((0, "jam"), (1, "free")):
        gaps = [gap(w, side) for w in pts]
        for i in range(len(pts) - 1):
            if gaps[i] * gaps[i + 1] < 0:
                near = pts[i]
                a = brentq(lambda x, near=near, side=side: gap(solve(near, a=x), side), pts[i + 1].a, pts[i].a, xtol=1e-10)
                out.append({"side": name, "a": float(a), "a_over_ac": float(a / mod.A_C),
                            "spinodal_outside_above": bool(gaps[i] < 0)})
    return out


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
    and their deviations from eq. (coex)."""
    mod = load_ref(ref)
    a = mod.A_C * (1 - eps**2)
    pt = converge_in_n(start(mod, eps, first_ring(eps)), tol=tol, m_max=m_max)
    d_jam, d_free = pt.h_jam - pt.theory_h_jam, pt.h_free - pt.theory_h_free
    return {"eps": eps, "a": a, "h_jam": pt.h_jam, "h_free": pt.h_free, "error": pt.error,
            "delta_jam": d_jam, "delta_free": d_free, "centre": 0.5 * (d_jam + d_free),
            "half_width": 0.5 * (d_free - d_jam),
            "delta_a_jam": float(mod.coexistence_curve(pt.h_jam) - a),
            "delta_a_free": float(mod.coexistence_curve(pt.h_free) - a),
            "N": pt.ladder[-1]["N"], "p": pt.ladder[-1]["p"]}


def near_critical(model, eps_values=(0.05, 0.07, 0.1, 0.14, 0.2), tol: float = 1e-12, m_max: int = 8192,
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
    mod = _module(model)
    rows = _run(engine, partial(near_critical_row, model_ref(mod), tol, m_max), [float(e) for e in eps_values],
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
    slope = np.polyfit(np.log(eps), np.log(np.abs(d)), 1)[0]
    local = math.log(abs(d[1] / d[0])) / math.log(eps[1] / eps[0])
    return {"power": float(slope), "power_smallest": float(local), **out}


# --- spinodal -----------------------------------------------------------------------------


def spinodal_curve(model, h_values) -> list[dict]:
    """The neutral curve a_n(h), eq. (neutral), on a grid of headways."""
    mod = _module(model)
    return [{"h": float(h), "a": float(mod.neutral_curve(h))} for h in h_values]


def spinodal_headways(model, a: float, h_span: float = 20.0) -> tuple[float, float]:
    """(h_lo, h_hi) with a_n = a: the uniform flow is linearly unstable for h_lo < h < h_hi (a < a_c)."""
    mod = _module(model)

    def g(h: float) -> float:
        return mod.neutral_curve(h) - a

    if g(mod.H_C) <= 0:
        raise ValueError(f"a = {a} is not below a_c = {mod.A_C}: no unstable headways")
    roots = []
    for direction in (-1.0, 1.0):
        grid = mod.H_C + direction * np.geomspace(1e-3, h_span, 400)
        grid = grid[grid > 0] if direction < 0 else grid
        vals = np.array([g(h) for h in grid])
        k = int(np.argmax(vals <= 0))
        if vals[k] > 0:
            roots.append(math.nan)
            continue
        inner = mod.H_C if k == 0 else grid[k - 1]
        roots.append(float(brentq(g, min(inner, grid[k]), max(inner, grid[k]), xtol=1e-13)))
    return roots[0], roots[1]


# --- fundamental diagram ------------------------------------------------------------------


def count_jams(r: np.ndarray, min_spread: float) -> int:
    """Jams of a lattice state: cyclic passages from below the lower quarter of the headway range
    to above the upper quarter (a Schmitt trigger, so noise does not count); 0 when the spread
    of the headways is below min_spread (a uniform flow)."""
    lo, hi = r.min(), r.max()
    if hi - lo < min_spread:
        return 0
    low, high = lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)
    start = int(np.argmin(r))  # begin inside a jam
    state, count = "low", 0
    for x in np.roll(r, -start):
        if state == "low" and x > high:
            state, count = "high", count + 1
        elif state == "high" and x < low:
            state = "low"
    return count


def lattice_plateaus(r: np.ndarray, h: float) -> tuple[float, float]:
    """(h_jam, h_free) of a lattice state with one jam: the headways of the cars midway between
    the crossings of the mid level; nan unless there are exactly two crossings."""
    n = len(r)
    level = 0.5 * (r.max() + r.min())
    s = r - level
    nxt = np.roll(s, -1)
    ups = np.nonzero((s < 0) & (nxt >= 0))[0]
    downs = np.nonzero((s >= 0) & (nxt < 0))[0]
    if len(ups) != 1 or len(downs) != 1:
        return math.nan, math.nan
    up, down = int(ups[0]), int(downs[0])
    free = (up + ((down - up) % n) // 2) % n
    jam = (down + ((up - down) % n) // 2) % n
    return float(h + r[jam]), float(h + r[free])


def _flux(mod, r_snapshots: np.ndarray, h: float) -> float:
    """rho times the mean car speed, averaged over snapshots: mean_n U(h_n) V(h_{n-1}) / h.

    (The state holds headways and their rates only; in a steady state the mean car speed
    equals the mean of the right-hand side U(h_n) V(h_{n-1}) of the car equation.)
    """
    site = np.vectorize(mod.site, otypes=[float, float])
    total = 0.0
    for r in r_snapshots:
        u, v = site(h + r)
        total += float(np.mean(u * np.roll(v, 1)))
    return total / len(r_snapshots) / h


def density_sweep(model, a: float, h_values, n_cars: int = 100, t_run: float = 3000.0, noise: float = 1e-4,
                  seed: int = 0, state=None, dt: float = 2.0**-4, min_spread: float = 0.05
                  ) -> tuple[list[dict], tuple[np.ndarray, np.ndarray]]:
    """Adiabatic sweep: at each h the run starts from the previous end state, rescaled to the new
    mean headway (headways times h_new / h_old), plus a seeded perturbation of size noise.

    Returns per h: flux (averaged over the last quarter of the run), extremes, plateaus and the
    number of jams of the end state (:func:`count_jams` with min_spread); and the last state
    (to start another sweep from).
    """
    mod = _module(model)
    rng = np.random.default_rng(seed)
    if state is None:
        state = (np.zeros(n_cars), np.zeros(n_cars))
    h_old = None
    out = []
    for h in h_values:
        r, v = state
        if h_old is not None:
            scale = h / h_old
            r, v = (h_old + r) * scale - h, v * scale
        r = r + noise * rng.standard_normal(n_cars)
        res = simulate(mod, n_cars, a=a, h=float(h), dt=dt, t_max=t_run, init="state", state=(r, v),
                       snapshot_interval=float(max(1, round(t_run / 40))))
        state = (res.r, res.v)
        h_old = float(h)
        tail = res.snapshots[3 * len(res.snapshots) // 4:]
        jams = count_jams(res.r, min_spread)
        hj, hf = lattice_plateaus(res.r, float(h)) if jams == 1 else (math.nan, math.nan)
        spread = float(res.r.max() - res.r.min())
        out.append({"h": float(h), "rho": 1.0 / float(h), "q": _flux(mod, tail, float(h)), "h_min": float(h + res.r.min()),
                    "h_max": float(h + res.r.max()), "spread": spread, "jams": jams, "h_jam": hj, "h_free": hf,
                    "seconds": res.metadata["wall_seconds"]})
    return out, state


def sweep_task(ref: tuple[str, dict], a: float, options: dict, item: dict) -> tuple[list[dict], tuple[np.ndarray, np.ndarray]]:
    """One density sweep (an engine task): item {"h": headways in order, "seed", "state": the start
    state (r, v) or None (the uniform flow)}; options: n_cars, t_run, noise, min_spread of
    :func:`density_sweep`. Returns its rows and its end state."""
    return density_sweep(load_ref(ref), a, np.asarray(item["h"], dtype=float), seed=item["seed"], state=item["state"],
                         **options)


def independent_sweeps(point: BinodalPoint, h_dense: float, spinodal_lo: float) -> bool:
    """True when the down sweep may start from the uniform flow instead of the up sweep's end state.

    The up sweep ends at its densest headway h_dense; below both the jam plateau (no jam exists
    there on a long ring: outside the binodal) and the spinodal (the uniform flow is linearly
    stable there) the uniform flow is the only state, and the up sweep's end is that flow plus
    decaying perturbations, like the uniform flow plus the down sweep's own seeded perturbation.
    (Measured on gov_paper at 0.8 a_c, 200 cars, 6000 per density: the same jammed ranges of
    both sweeps either way; the number of coarsening jams and the fluxes differ, as for another
    seed.)
    """
    return h_dense < min(point.h_jam, spinodal_lo)


def fundamental_diagram(model, a: float, point: BinodalPoint, n_cars: int = 100, t_run: float = 3000.0,
                        dh: float = 0.05, margin: float = 0.4, noise: float = 1e-4, seed: int = 0,
                        engine: Engine | None = None) -> dict:
    """Uniform flux (with its stability), the jam line of the binodal point at a, and the two sweeps.

    The sweeps run over h from point.h_free + margin down to point.h_jam - margin (density up,
    seed) and back (density down, seed + 1). The down sweep starts from the uniform flow, in
    parallel with the up sweep (two engine tasks; engine None: in this process), where
    :func:`independent_sweeps` allows it, and from the end state of the up sweep otherwise; and
    again from that end state if the up sweep did not end in the uniform flow after all (a jam
    at its densest point).
    """
    mod = _module(model)
    h_lo, h_hi = max(0.05, point.h_jam - margin), point.h_free + margin
    s_lo, s_hi = spinodal_headways(mod, a)
    grid = np.linspace(h_lo, h_hi, 400)

    def phase(h: float) -> str:
        if s_lo < h < s_hi:
            return "unstable"
        if point.h_jam < h < point.h_free:
            return "metastable"
        return "stable"

    uniform = [{"h": float(h), "rho": 1.0 / h, "q": float(flow_speed(mod, h) / h), "phase": phase(h)} for h in grid]
    w_jam, w_free = flow_speed(mod, [point.h_jam, point.h_free])
    jam_line = {"rho": [1.0 / point.h_free, 1.0 / point.h_jam], "q": [float(w_free / point.h_free), float(w_jam / point.h_jam)]}
    sweep_h = np.round(np.arange(h_hi, h_lo - 1e-9, -dh), 10)
    t0 = time.perf_counter()
    options = {"n_cars": n_cars, "t_run": t_run, "noise": noise, "min_spread": 0.1 * (point.h_free - point.h_jam)}
    task = partial(sweep_task, model_ref(mod), a, options)
    up_item = {"h": sweep_h, "seed": seed, "state": None}
    down_item = {"h": sweep_h[::-1], "seed": seed + 1, "state": None}
    name = mod.MODEL["name"]
    start_down = "uniform" if independent_sweeps(point, float(sweep_h[-1]), s_lo) else "up_end"
    if start_down == "uniform":
        (up, state), (down, _) = _run(engine, task, [up_item, down_item], f"{name} density sweeps")
        if up[-1]["jams"] > 0:  # the up sweep did not end in the uniform flow: the down sweep must start from it
            start_down = "up_end (the up sweep ended jammed)"
    else:
        ((up, state),) = _run(engine, task, [up_item], f"{name} density sweep up")
    if start_down != "uniform":
        ((down, _),) = _run(engine, task, [{**down_item, "state": state}], f"{name} density sweep down")
    return {"a": a, "binodal": {"h_jam": point.h_jam, "h_free": point.h_free}, "spinodal": {"h_lo": s_lo, "h_hi": s_hi},
            "uniform": uniform, "jam_line": jam_line,
            "sweep": {"n_cars": n_cars, "t_run": t_run, "noise": noise, "dh": dh, "seed": seed, "seeds": [seed, seed + 1],
                      "down_start": start_down, "up": up, "down": down, "seconds": time.perf_counter() - t0},
            "hysteresis": hysteresis(up, down, point)}


def hysteresis(up: list[dict], down: list[dict], point: BinodalPoint) -> dict:
    """The headway ranges in which each sweep ended jammed (at least one jam), beside the binodal."""

    def jammed(rows):
        hs = [r["h"] for r in rows if r["jams"] > 0]
        return [min(hs), max(hs)] if hs else None

    return {"up_jammed_h": jammed(up), "down_jammed_h": jammed(down), "binodal": [point.h_jam, point.h_free]}


# --- output -------------------------------------------------------------------------------


def summary_markdown(data: dict) -> str:
    """A Markdown summary of a phase_diagram.json record: the binodal table with the theory, the
    convergence in N, the branch's end, the eps -> 0 deviation and the hysteresis."""
    meta = data["metadata"]
    a_c = meta["constants"]["a_c"]
    lines = [f"# Phase diagram of {meta['model']}", "",
             f"Written by `python -m runtime phase-diagram {meta['model']}` (runtime {meta['code_version']['runtime']}, "
             f"git {meta['code_version']['git']}; model sha256 {meta['sha256'][:16]}...; {meta['seconds']['total']:.0f} s). "
             "Figures: phase_diagram.png, fundamental_diagram.png.", "",
             "## Binodal (N -> infinity) beside eq. (coex)", "",
             "| a/a_c | h_jam | h_free | v (cars/time) | theory h_jam | theory h_free | rings N | p | last change |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in data["binodal"]:
        rings = ", ".join(str(r["N"]) for r in p["ladder"])
        lines.append(f"| {p['a'] / a_c:.3f} | {p['h_jam']:.10f} | {p['h_free']:.10f} | {p['v']:.8f} | "
                     f"{p['theory_h_jam']:.6f} | {p['theory_h_free']:.6f} | {rings} | {p['ladder'][-1]['p']} | {p['error']:.1e} |")
    br = data["branch"]
    lines += ["", f"Branch (pseudo-arclength on {br['points'][0]['N']} cars, {len(br['points'])} points): stopped by "
              f"{br['stopped_by']}" + (f"; the smallest headway is 0 at a = {br['collision']['a']:.8g} = "
                                        f"{br['collision']['a'] / a_c:.6f} a_c (h_jam there {br['collision']['h_jam']:.2e})"
                                        if br.get("collision") else "") + (f"; folds at {br['folds']}" if br["folds"] else
                                                                              "; no fold") + "."]
    for c in data.get("spinodal_crossings") or []:
        lines.append(f"The spinodal crosses the binodal on the {c['side']} side at a = {c['a_over_ac']:.6f} a_c "
                     f"({'above' if c['spinodal_outside_above'] else 'below'} it the {c['side']} plateau is linearly "
                     "unstable as a uniform flow: no metastable band on that side).")
    ind = data.get("mean_headway_independence")
    if ind:
        worst = max(max(abs(r["d_jam"]), abs(r["d_free"])) for r in ind["rows"])
        fr = ", ".join(f"{r['fraction']:.2f}" for r in ind["rows"])
        lines.append(f"Mean-headway independence at a = {ind['a'] / a_c:.3f} a_c, N = {ind['N']}: jam fractions {fr} "
                     f"instead of 1/2 change the plateaus by at most {worst:.1e}.")
    nc = data.get("near_critical")
    if nc:
        lines += ["", "## Deviation from eq. (coex) as eps -> 0 (a = a_c (1 - eps^2))", "",
                  "| eps | N | h_jam - (h_c - A eps) | h_free - (h_c + A eps) | centre shift | half-width change |",
                  "|---|---|---|---|---|---|"]
        for r in nc["rows"]:
            lines.append(f"| {r['eps']:g} | {r['N']} | {r['delta_jam']:.6e} | {r['delta_free']:.6e} | {r['centre']:.6e} | "
                         f"{r['half_width']:.6e} |")
        for key in ("centre", "half_width", "delta_jam", "delta_free"):
            f = nc["fits"][key]
            power = "vanishes" if f["power"] is None else f"power {f['power']:.3f} (smallest pair {f['power_smallest']:.3f})"
            lines.append(f"- {key}: {power}; fit c2 eps^2 + c3 eps^3 + c4 eps^4: c2 = {f['c2']:.5g}, "
                         f"c3 = {f.get('c3', math.nan):.5g}")
    fd = data["fundamental"]
    hy, sw = fd["hysteresis"], fd["sweep"]
    lines += ["", f"## Fundamental diagram at a = {fd['a'] / a_c:.3f} a_c", "",
              f"Binodal h_jam, h_free = {fd['binodal']['h_jam']:.6f}, {fd['binodal']['h_free']:.6f}; spinodal "
              f"h_lo, h_hi = {fd['spinodal']['h_lo']:.6f}, {fd['spinodal']['h_hi']:.6f}. Sweeps: {sw['n_cars']} cars, "
              f"{sw['t_run']:g} time units per density, dh = {sw['dh']}, noise {sw['noise']:g} ({sw['seconds']:.0f} s). "
              f"Density up: jammed for h in {_span(hy['up_jammed_h'])}; density down: jammed for h in "
              f"{_span(hy['down_jammed_h'])}."]
    return "\n".join(lines) + "\n"


def _span(pair) -> str:
    return "none" if not pair else f"[{pair[0]:.4f}, {pair[1]:.4f}]"


def _git_version() -> str:
    """The commit of the code (git rev-parse), or "unknown" outside a repository."""
    try:
        done = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip() or "unknown"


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


def _check_inputs(name: str, workers, scheduler, seed) -> None:
    """One-line errors for the engine's and the sweeps' arguments, before anything is computed."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise UsageError(f"{name}: workers = {workers!r}: need an integer >= 0 (0 or 1: in this process)")
    if workers is not None and scheduler is not None:
        raise UsageError(f"{name}: give workers (a local cluster) or scheduler (an existing one), not both")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"{name}: seed = {seed!r}: need an integer >= 0")


def phase_diagram(model, a_values=None, out: str | Path = "phase", a_fundamental: float | None = None,
                  sweep: dict | None = None, checks: bool = True, near_critical_eps=(0.05, 0.07, 0.1, 0.14, 0.2),
                  tol: float = 1e-12, m_max: int = 8192, a_stop: float | None = None, progress=None,
                  workers: int | None = None, scheduler: str | None = None, engine: Engine | None = None,
                  force: bool = False) -> Path:
    """Compute the phase diagram of a generated model and write DIR/phase_diagram.json and figures.

    a_values: drags of the binodal table (default DEFAULT_A_OVER_AC a_c); a_fundamental: the
    drag of the fundamental diagram (default 0.8 a_c); sweep: keyword arguments of
    :func:`fundamental_diagram` (default n_cars 200, t_run 6000, seed 0); checks: also run
    :func:`near_critical` at near_critical_eps and :func:`mean_headway_independence`; tol, m_max: see :func:`converge_in_n`; a_stop:
    where the branch stops at the latest (default: 0.05 a_c without a_values, so the branch
    goes as far as it goes, else just below the smallest of them); progress: called with each
    point of the branch.

    workers, scheduler: the backend of the independent tasks (:class:`runtime.core.engine.Engine`:
    None every core, 0 or 1 in this process, K local workers; or an existing cluster's address),
    or engine: an open Engine. The record is the same, bit for bit, on every backend.

    out: the record's folder, checked before anything is computed: empty, missing, or holding a
    phase diagram of the same model and mode (checks or quick), unless force. The files are
    written into a staging folder and moved in only when all are complete, so an error or an
    interrupt leaves the previous record as it was.
    """
    t0 = time.perf_counter()
    mod = _module(model)
    name = mod.MODEL["name"]
    sweep = {"n_cars": 200, "t_run": 6000.0, "seed": 0, **(sweep or {})}
    _check_inputs(name, workers, scheduler, sweep["seed"])
    folder = check_output_folder(Path(out), name, not checks, force, record=RECORD, kind="phase diagram")
    a_fd = float(a_fundamental if a_fundamental is not None else 0.8 * mod.A_C)
    a_list = sorted({*(float(a) for a in (a_values or [x * mod.A_C for x in DEFAULT_A_OVER_AC])), a_fd}, reverse=True)
    if a_stop is None:
        a_stop = 0.05 * mod.A_C if a_values is None else 0.98 * min(a_list)
    ref = model_ref(mod)
    own = engine is None
    engine = Engine(workers=workers, scheduler=scheduler) if own else engine
    try:
        bn = binodal(mod, a_list, tol=tol, m_max=m_max, a_stop=a_stop, progress=progress, engine=engine)
        fd_point = next((p for p in bn.points if p.a == a_fd), None)
        if fd_point is None:
            raise UsageError(f"{name}: no jam at a = {a_fd:.6g} (the branch stopped: {bn.branch.stopped_by})")
        fd = fundamental_diagram(mod, a_fd, fd_point, **sweep, engine=engine)
        t1 = time.perf_counter()
        crossings = spinodal_crossings(mod, bn.branch)
        independence, nc = None, None
        if checks:
            at_fd = bn.branch.at.get(a_fd)
            items = [{"kind": "independence", "a": a_fd, "wave": None if at_fd is None else wave_data(at_fd)}]
            items += [{"kind": "near_critical", "eps": float(e)} for e in near_critical_eps]
            independence, *rows = _run(engine, partial(check_task, ref, tol, m_max), items, f"{name} checks")
            nc = near_critical_fits(rows)
        t2 = time.perf_counter()
        backend = {"backend": engine.backend, "workers": engine.n_workers}
    finally:
        if own:
            engine.close()
    h_grid = np.linspace(max(0.02, min(p.h_jam for p in bn.points) - 0.3), max(p.h_free for p in bn.points) + 0.5, 300)
    data = {
        "binodal": [p.row() for p in bn.points],
        "spinodal": spinodal_curve(mod, h_grid),
        "fundamental": fd,
        "branch": {"stopped_by": bn.branch.stopped_by, "folds": bn.branch.folds, "collision": bn.collision,
                   "points": [{"a": w.a, "h": w.h, "v": w.v, "p": w.p, "N": w.n_cars, "h_jam": w.plateaus().h_jam,
                               "h_free": w.plateaus().h_free} for w in bn.branch.points]},
        "spinodal_crossings": crossings,
        "mean_headway_independence": independence,
        "near_critical": nc,
        "quick": not checks,
        "metadata": {"model": name, "sha256": mod.MODEL["sha256"], "generated_sha256": generated_sha256(mod),
                     "bound_parameters": ref[1],
                     "parameters": {"a_values": a_list, "a_fundamental": a_fd, "tol": tol, "m_max": m_max, "a_stop": a_stop,
                                    "branch_eps": BRANCH_EPS, "branch_N": BRANCH_N, "sweep": sweep,
                                    "checks": checks, "near_critical_eps": list(near_critical_eps)},
                     "seeds": {"sweep_up": sweep["seed"], "sweep_down": sweep["seed"] + 1},
                     "engine": backend,
                     "constants": {"a_c": mod.A_C, "h_c": mod.H_C, "A": mod.AMPLITUDE},
                     "code_version": {"runtime": __version__, "phase": PHASE_VERSION, "git": _git_version()},
                     "seconds": {"binodal": bn.seconds, "sweeps": fd["sweep"]["seconds"], "checks": t2 - t1,
                                 "total": time.perf_counter() - t0}},
    }
    from .phase_plots import plot_fundamental, plot_phase

    with staged_folder(folder, record=RECORD) as staging:
        (staging / "phase_diagram.md").write_text(summary_markdown(data), encoding="utf-8")
        plot_phase(data, staging / "phase_diagram.png")
        plot_fundamental(data, staging / "fundamental_diagram.png")
        data["metadata"]["files"] = record_files(staging, RECORD)
        (staging / RECORD).write_text(json.dumps(data, indent=1, allow_nan=True), encoding="utf-8")
    return folder / RECORD


# --- command line -------------------------------------------------------------------------


def run_cli(args) -> str:
    """Run the ``phase-diagram`` subcommand; returns a one-line summary."""
    path = phase_diagram(args.model, a_values=args.a, out=args.out, a_fundamental=args.a_fundamental,
                         sweep={"n_cars": args.sweep_n, "t_run": args.sweep_t, "seed": args.seed}, tol=args.tol,
                         checks=not args.quick, workers=args.workers, scheduler=args.scheduler, force=args.force)
    data = json.loads(path.read_text())
    rows = data["binodal"]
    meta = data["metadata"]
    return (f"{path}: {meta['model']}, {len(rows)} binodal points, a = {rows[-1]['a']:.4g} .. {rows[0]['a']:.4g}; "
            f"branch: {data['branch']['stopped_by']} ({meta['seconds']['total']:.0f} s, {meta['engine']['backend']})")
