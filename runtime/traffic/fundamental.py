"""The fundamental diagram of a generated traffic model at one drag a, with adiabatic density sweeps.

The flux q = rho w(1/rho) of the uniform flow (stable, metastable, unstable), the jam line (the
flux of the jammed state, linear in rho between the two plateau densities of the binodal), and
adiabatic density sweeps of the RK4 simulator up and down (each run starts from the previous end
state, rescaled to the new mean headway), which show the hysteresis loop. The down sweep starts at
the dense end from the uniform flow (plus its own seeded perturbation), where that flow is the
only state (outside the binodal and the spinodal), so the two sweeps are independent. A law
(runtime.law) is swept by its own simulator, the same way (:func:`_law_density_sweep`).
"""

from __future__ import annotations

import math
import time
from functools import partial

import numpy as np

from ..core.bound import bind
from ..core.engine import Engine
from .binodal import BinodalPoint, flow_speed
from .continuation import is_law
from .phase_defaults import SWEEP_N_CARS, SWEEP_SEED, SWEEP_T_RUN
from .phase_tasks import bound_module, load_ref, model_ref, run_tasks
from .phase_theory import equilibrium_floor
from .simulate import simulate
from .spinodal import spinodal_headways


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


def density_sweep(model, a: float, h_values, n_cars: int = SWEEP_N_CARS, t_run: float = SWEEP_T_RUN,
                  noise: float = 1e-4, seed: int = SWEEP_SEED, state=None, dt: float = 2.0**-4, min_spread: float = 0.05
                  ) -> tuple[list[dict], tuple[np.ndarray, np.ndarray]]:
    """Adiabatic sweep: at each h the run starts from the previous end state, rescaled to the new
    mean headway (headways times h_new / h_old), plus a seeded perturbation of size noise.

    Returns per h: flux (averaged over the last quarter of the run), extremes, plateaus and the
    number of jams of the end state (:func:`count_jams` with min_spread); and the last state
    (to start another sweep from).
    """
    mod = bound_module(model)
    if is_law(mod):
        return _law_density_sweep(mod, a, h_values, n_cars, t_run, noise, seed, state, dt, min_spread)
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


def _law_density_sweep(mod, a: float, h_values, n_cars: int, t_run: float, noise: float, seed: int, state, dt: float,
                       min_spread: float) -> tuple[list[dict], tuple[np.ndarray, np.ndarray]]:
    """:func:`density_sweep` for a law (runtime.law.simulate, init "state"): the state is (headways, speeds);
    a new mean headway scales the headways and shifts the speeds by V_e(h_new) - V_e(h_old); the seeded
    perturbation of the headways has its mean removed (the ring's length is N h). The flux is rho times
    the mean speed of the cars, averaged over the samples of the last quarter of the run."""
    from ..law.simulate import simulate as simulate_law

    at_a = bind(mod, {mod.CONTROL: float(a)})
    rng = np.random.default_rng(seed)
    h_old = None
    out = []
    for h in h_values:
        h = float(h)
        if state is None:
            gaps, speeds = np.full(n_cars, h), np.full(n_cars, float(flow_speed(mod, h, a)))
        else:
            gaps, speeds = (np.asarray(x, dtype=float) for x in state)
            if h_old is not None:
                gaps, speeds = gaps * (h / h_old), speeds + float(flow_speed(mod, h, a) - flow_speed(mod, h_old, a))
        kick = noise * rng.standard_normal(n_cars)
        gaps = gaps + (kick - kick.mean())
        gaps += h - gaps.mean()
        res = simulate_law(at_a, n_cars, h=h, dt=dt, t_max=t_run, init="state", state=(gaps, speeds), seed=seed)
        state = (np.array(res.headway), np.array(res.v))
        h_old = h
        r = res.headway - h
        tail = res.v_mean[3 * len(res.v_mean) // 4:]
        jams = count_jams(r, min_spread)
        hj, hf = lattice_plateaus(r, h) if jams == 1 else (math.nan, math.nan)
        out.append({"h": h, "rho": 1.0 / h, "q": float(np.mean(tail)) / h, "h_min": float(res.headway.min()),
                    "h_max": float(res.headway.max()), "spread": float(r.max() - r.min()), "jams": jams, "h_jam": hj,
                    "h_free": hf, "seconds": res.metadata["wall_seconds"]})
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


def fundamental_diagram(model, a: float, point: BinodalPoint, n_cars: int = SWEEP_N_CARS, t_run: float = SWEEP_T_RUN,
                        dh: float = 0.05, margin: float = 0.4, noise: float = 1e-4, seed: int = SWEEP_SEED,
                        engine: Engine | None = None) -> dict:
    """Uniform flux (with its stability), the jam line of the binodal point at a, and the two sweeps.

    The sweeps run over h from point.h_free + margin down to point.h_jam - margin (density up,
    seed) and back (density down, seed + 1). The down sweep starts from the uniform flow, in
    parallel with the up sweep (two engine tasks; engine None: in this process), where
    :func:`independent_sweeps` allows it, and from the end state of the up sweep otherwise; and
    again from that end state if the up sweep did not end in the uniform flow after all (a jam
    at its densest point).
    """
    mod = bound_module(model)
    if is_law(mod):  # margin and dh in units of the plateaus' distance; nothing below the law's minimum headway
        width = point.h_free - point.h_jam
        margin, dh = margin * width, dh * width
        floor = equilibrium_floor(mod, a, point.h_free)  # no uniform flow to sweep below it
        h_lo, h_hi = max(floor + 0.05 * width, point.h_jam - margin), point.h_free + margin
    else:
        h_lo, h_hi = max(0.05, point.h_jam - margin), point.h_free + margin
    s_lo, s_hi = spinodal_headways(mod, a)
    grid = np.linspace(h_lo, h_hi, 400)

    def phase(h: float) -> str:
        if s_lo < h < s_hi:
            return "unstable"
        if point.h_jam < h < point.h_free:
            return "metastable"
        return "stable"

    uniform = [{"h": float(h), "rho": 1.0 / h, "q": float(flow_speed(mod, h, a) / h), "phase": phase(h)} for h in grid]
    w_jam, w_free = flow_speed(mod, [point.h_jam, point.h_free], a)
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
        (up, state), (down, _) = run_tasks(engine, task, [up_item, down_item], f"{name} density sweeps")
        if up[-1]["jams"] > 0:  # the up sweep did not end in the uniform flow: the down sweep must start from it
            start_down = "up_end (the up sweep ended jammed)"
    else:
        ((up, state),) = run_tasks(engine, task, [up_item], f"{name} density sweep up")
    if start_down != "uniform":
        ((down, _),) = run_tasks(engine, task, [{**down_item, "state": state}], f"{name} density sweep down")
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
